// Iso-contour shrinking (paper Section 6.1): each vertex moves to the length-weighted centroid
// of the contour of the field through its own level.
#include <cmath>
#include <stdexcept>
#include <string>

#include "spectralpose/skeleton.hpp"

namespace spectralpose {

std::vector<double> shrink(const double* vertices, std::int64_t n, const std::int64_t* faces,
                           std::int64_t m, const double* field, std::int64_t iterations) {
  if (iterations < 0 || iterations > 1000) {
    throw std::invalid_argument("iterations: expected 0 to 1000 (got " +
                                std::to_string(iterations) + ")");
  }
  const Halfedges he = make_halfedges(vertices, n, faces, m);
  std::vector<double> x(vertices, vertices + 3 * n), y(x);
  std::vector<std::int64_t> stamp(static_cast<std::size_t>(he.n_faces), -1);
  const double* f = field;
  std::int64_t tick = 0;

  for (std::int64_t it = 0; it < iterations; ++it) {
    for (std::int64_t v = 0; v < n; ++v) {
      const double fv = f[v];
      // above(u): key(u) >= key(v), key = (f, index)
      auto above = [&](std::int64_t u) { return f[u] > fv || (f[u] == fv && u >= v); };
      auto from = [&](std::int64_t h) { return static_cast<std::int64_t>(he.to[h ^ 1]); };
      // crossing of an up half-edge h (from below to above)
      auto point = [&](std::int64_t h, double* p) {
        const std::int64_t a = from(h), b = he.to[h];
        const double df = f[b] - f[a];
        double t = df > 0 ? (fv - f[a]) / df : 0.5;
        t = t < 0 ? 0 : (t > 1 ? 1 : t);
        for (int d = 0; d < 3; ++d) p[d] = x[3 * a + d] + t * (x[3 * b + d] - x[3 * a + d]);
      };
      double sum[3] = {0, 0, 0}, total = 0;
      auto add = [&](std::int64_t up, std::int64_t down) {
        double p[3], q[3];
        point(up, p);
        point(down ^ 1, q);
        const double len =
            std::sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                      (p[2] - q[2]) * (p[2] - q[2]));
        for (int d = 0; d < 3; ++d) sum[d] += 0.5 * len * (p[d] + q[d]);
        total += len;
      };
      ++tick;
      for (std::int64_t k = he.ring_offset[v]; k < he.ring_offset[v + 1]; ++k) {
        const std::int64_t ho = he.ring[k];  // v -> u
        if (above(he.to[ho])) continue;      // only edges to lower neighbours
        // forward from the up half-edge u -> v
        std::int64_t h = ho ^ 1;
        for (std::int64_t steps = 0; steps <= he.n_faces; ++steps) {
          const std::int64_t fc = he.face[h];
          if (fc < 0 || stamp[fc] == tick) break;
          stamp[fc] = tick;
          const std::int64_t h1 = he.next[h];
          const std::int64_t g = (above(from(h1)) && !above(he.to[h1])) ? h1 : he.next[h1];
          add(h, g);
          h = g ^ 1;
        }
        // backward from the down half-edge v -> u
        std::int64_t g = ho;
        for (std::int64_t steps = 0; steps <= he.n_faces; ++steps) {
          const std::int64_t fc = he.face[g];
          if (fc < 0 || stamp[fc] == tick) break;
          stamp[fc] = tick;
          const std::int64_t g1 = he.next[g];
          const std::int64_t up = (!above(from(g1)) && above(he.to[g1])) ? g1 : he.next[g1];
          add(up, g);
          g = up ^ 1;
        }
      }
      if (total > 0) {
        for (int d = 0; d < 3; ++d) y[3 * v + d] = sum[d] / total;
      } else {
        for (int d = 0; d < 3; ++d) y[3 * v + d] = x[3 * v + d];
      }
    }
    x.swap(y);
  }
  return x;
}

}  // namespace spectralpose
