// Iso-contour shrinking (paper Section 6.1): each vertex moves to the length-weighted centroid
// of the contour of the field through its own level.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <thread>

#include "spectralpose/skeleton.hpp"

namespace spectralpose {
namespace {

// Packed layouts for the inner loop (one cache line holds a vertex's position and value, one
// load a half-edge's target, successor and face): tracing is bound by these random loads.
struct Corner {
  double x, y, z, f;
};
struct Step {
  std::int32_t to, next, face, pad;
};

// One round for the vertices [begin, end): reads xf, writes y. `stamp` has one entry per face.
void shrink_range(const Halfedges& he, const Step* hs, const Corner* xf, double* y,
                  std::int64_t begin, std::int64_t end, std::vector<std::int64_t>& stamp,
                  std::int64_t& tick) {
  for (std::int64_t v = begin; v < end; ++v) {
    const double fv = xf[v].f;
    // above(u): key(u) >= key(v), key = (f, index)
    // (branch-free: which neighbour is above is a coin flip along a contour)
    auto above = [&](std::int64_t u) {
      const double fu = xf[u].f;
      return static_cast<bool>((fu > fv) | ((fu == fv) & (u >= v)));
    };
    // crossing of an up half-edge h (from below to above)
    auto point = [&](std::int64_t h, double* p) {
      const Corner& a = xf[hs[h ^ 1].to];
      const Corner& b = xf[hs[h].to];
      const double df = b.f - a.f;
      double t = df > 0 ? (fv - a.f) / df : 0.5;
      t = std::min(std::max(t, 0.0), 1.0);
      p[0] = a.x + t * (b.x - a.x);
      p[1] = a.y + t * (b.y - a.y);
      p[2] = a.z + t * (b.z - a.z);
    };
    double sum[3] = {0, 0, 0}, total = 0;
    // segment from crossing p to crossing q (the same order and formula as the twin)
    auto add = [&](const double* p, const double* q) {
      const double len =
          std::sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                    (p[2] - q[2]) * (p[2] - q[2]));
      for (int d = 0; d < 3; ++d) sum[d] += 0.5 * len * (p[d] + q[d]);
      total += len;
    };
    ++tick;
    for (std::int64_t k = he.ring_offset[v]; k < he.ring_offset[v + 1]; ++k) {
      const std::int64_t ho = he.ring[k];  // v -> u
      if (above(hs[ho].to)) continue;      // only edges to lower neighbours
      // forward from the up half-edge u -> v; each crossing is computed once and carried
      double p[3], q[3];
      std::int64_t h = ho ^ 1;
      point(h, p);
      for (std::int64_t steps = 0; steps <= he.n_faces; ++steps) {
        const std::int64_t fc = hs[h].face;
        if (fc < 0 || stamp[fc] == tick) break;
        stamp[fc] = tick;
        // to[h] is above: the next half-edge goes down iff its target is below
        const std::int64_t h1 = hs[h].next;
        const Step s1 = hs[h1];
        const std::int64_t g = above(s1.to) ? s1.next : h1;
        point(g ^ 1, q);
        add(p, q);
        h = g ^ 1;
        std::copy(q, q + 3, p);
      }
      // backward from the down half-edge v -> u
      std::int64_t g = ho;
      point(g ^ 1, q);
      for (std::int64_t steps = 0; steps <= he.n_faces; ++steps) {
        const std::int64_t fc = hs[g].face;
        if (fc < 0 || stamp[fc] == tick) break;
        stamp[fc] = tick;
        // to[g] is below: the next half-edge goes up iff its target is above
        const std::int64_t g1 = hs[g].next;
        const Step s1 = hs[g1];
        const std::int64_t up = above(s1.to) ? g1 : s1.next;
        point(up, p);
        add(p, q);
        g = up ^ 1;
        std::copy(p, p + 3, q);
      }
    }
    if (total > 0) {
      for (int d = 0; d < 3; ++d) y[3 * v + d] = sum[d] / total;
    } else {
      y[3 * v] = xf[v].x;
      y[3 * v + 1] = xf[v].y;
      y[3 * v + 2] = xf[v].z;
    }
  }
}

}  // namespace

std::vector<double> shrink(const double* vertices, std::int64_t n, const std::int64_t* faces,
                           std::int64_t m, const double* field, std::int64_t iterations,
                           int threads) {
  if (iterations < 0 || iterations > 1000) {
    throw std::invalid_argument("iterations: expected 0 to 1000 (got " +
                                std::to_string(iterations) + ")");
  }
  return shrink(make_halfedges(vertices, n, faces, m), vertices, field, iterations, threads);
}

std::vector<double> shrink(const Halfedges& he, const double* vertices, const double* field,
                           std::int64_t iterations, int threads) {
  if (iterations < 0 || iterations > 1000) {
    throw std::invalid_argument("iterations: expected 0 to 1000 (got " +
                                std::to_string(iterations) + ")");
  }
  if (threads <= 0) threads = static_cast<int>(std::thread::hardware_concurrency());
  const std::int64_t n = he.n_vertices;
  // at least ~4k vertices per thread, at most 16 threads
  threads = static_cast<int>(
      std::clamp<std::int64_t>(std::min<std::int64_t>(threads, n / 4096), 1, 16));
  std::vector<double> x(vertices, vertices + 3 * n), y(x);
  const std::int64_t nh = he.n_halfedges();
  std::vector<Step> hs(static_cast<std::size_t>(nh));
  for (std::int64_t h = 0; h < nh; ++h) hs[h] = {he.to[h], he.next[h], he.face[h], 0};
  std::vector<Corner> xf(static_cast<std::size_t>(n));
  std::vector<std::vector<std::int64_t>> stamps(
      static_cast<std::size_t>(threads),
      std::vector<std::int64_t>(static_cast<std::size_t>(he.n_faces), -1));
  std::vector<std::int64_t> ticks(static_cast<std::size_t>(threads), 0);
  for (std::int64_t it = 0; it < iterations; ++it) {
    for (std::int64_t v = 0; v < n; ++v) xf[v] = {x[3 * v], x[3 * v + 1], x[3 * v + 2], field[v]};
    if (threads == 1) {
      shrink_range(he, hs.data(), xf.data(), y.data(), 0, n, stamps[0], ticks[0]);
    } else {
      std::vector<std::thread> pool;
      for (int t = 0; t < threads; ++t) {
        const std::int64_t b = n * t / threads, e = n * (t + 1) / threads;
        pool.emplace_back([&, t, b, e] {
          shrink_range(he, hs.data(), xf.data(), y.data(), b, e, stamps[t], ticks[t]);
        });
      }
      for (auto& th : pool) th.join();
    }
    x.swap(y);
  }
  return x;
}

}  // namespace spectralpose
