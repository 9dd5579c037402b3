// Iso-contours of a per-vertex field at one level, traced face to face over half-edges.
#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <utility>

#include "spectralpose/skeleton.hpp"

namespace spectralpose {

Contours iso_contours(const double* vertices, std::int64_t n, const std::int64_t* faces,
                      std::int64_t m, const double* field, double level) {
  if (!std::isfinite(level)) throw std::invalid_argument("level: must be finite");
  return iso_contours(make_halfedges(vertices, n, faces, m), vertices, field, level);
}

Contours iso_contours(const Halfedges& he, const double* vertices, const double* field,
                      double level) {
  if (!std::isfinite(level)) throw std::invalid_argument("level: must be finite");
  const std::int64_t n = he.n_vertices;
  const std::int64_t nh = he.n_halfedges();
  std::vector<char> above(static_cast<std::size_t>(n));
  for (std::int64_t v = 0; v < n; ++v) above[v] = field[v] >= level ? 1 : 0;
  auto from = [&](std::int64_t h) { return he.to[h ^ 1]; };
  auto is_up = [&](std::int64_t h) { return !above[from(h)] && above[he.to[h]]; };
  auto is_down = [&](std::int64_t h) { return above[from(h)] && !above[he.to[h]]; };

  struct Raw {
    std::vector<std::int64_t> hs;  // up half-edges, one per crossing
    bool closed;
  };
  std::vector<Raw> raw;
  std::vector<char> visited(static_cast<std::size_t>(he.n_faces), 0);
  auto down_of = [&](std::int64_t h) {
    const std::int64_t h1 = he.next[h];
    return is_down(h1) ? h1 : static_cast<std::int64_t>(he.next[h1]);
  };

  // chains: enter from a boundary half-edge that goes above -> below
  for (std::int64_t b = 0; b < nh; ++b) {
    if (he.face[b] >= 0 || !is_down(b)) continue;
    Raw r{{}, false};
    std::int64_t h = b ^ 1;
    r.hs.push_back(h);
    for (std::int64_t steps = 0; steps <= he.n_faces; ++steps) {
      const std::int64_t f = he.face[h];
      visited[f] = 1;
      h = down_of(h) ^ 1;
      r.hs.push_back(h);
      if (he.face[h] < 0) break;
    }
    raw.push_back(std::move(r));
  }
  // loops: every face with a crossing not reached by a chain
  for (std::int64_t f = 0; f < he.n_faces; ++f) {
    if (visited[f]) continue;
    const std::int64_t h0 = he.face_halfedge[f];
    std::int64_t start = -1;
    for (std::int64_t h = h0, k = 0; k < 3; ++k, h = he.next[h]) {
      if (is_up(h)) start = h;
    }
    if (start < 0) continue;
    Raw r{{}, true};
    std::int64_t h = start;
    for (std::int64_t steps = 0; steps <= he.n_faces; ++steps) {
      r.hs.push_back(h);
      visited[he.face[h]] = 1;
      h = down_of(h) ^ 1;
      if (h == start || he.face[h] < 0) break;
    }
    raw.push_back(std::move(r));
  }

  // canonical form: a loop starts at its smallest edge; polylines sorted by their smallest edge
  auto key = [&](std::int64_t h) { return std::make_pair(from(h), he.to[h]); };
  std::vector<std::pair<std::int64_t, std::int64_t>> smallest(raw.size());
  for (std::size_t p = 0; p < raw.size(); ++p) {
    auto& hs = raw[p].hs;
    std::size_t best = 0;
    for (std::size_t k = 1; k < hs.size(); ++k) {
      if (key(hs[k]) < key(hs[best])) best = k;
    }
    smallest[p] = key(hs[best]);
    if (raw[p].closed) std::rotate(hs.begin(), hs.begin() + static_cast<std::ptrdiff_t>(best), hs.end());
  }
  std::vector<std::size_t> order(raw.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return smallest[a] < smallest[b]; });

  Contours out;
  for (std::size_t p : order) {
    for (std::int64_t h : raw[p].hs) {
      const std::int64_t a = from(h), b = he.to[h];
      const double t = (level - field[a]) / (field[b] - field[a]);
      out.edge_a.push_back(a);
      out.edge_b.push_back(b);
      out.t.push_back(t);
      for (int d = 0; d < 3; ++d) {
        const double pa = vertices[3 * a + d], pb = vertices[3 * b + d];
        out.points.push_back(pa + t * (pb - pa));
      }
    }
    out.offsets.push_back(static_cast<std::int64_t>(out.t.size()));
    out.closed.push_back(raw[p].closed ? 1 : 0);
  }
  return out;
}

}  // namespace spectralpose
