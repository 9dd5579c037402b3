// Reeb graph of a piecewise-linear field on a triangulated surface.
//
// Sweep formulation. Order vertices by key (f, index); "half-rank" s is the level between the
// vertices of rank s and s + 1, whose level set crosses the edges (a, b) with
// rank(a) <= s < rank(b). The critical ranks k_0 = 0 < k_1 < ... cut the half-ranks into
// segments [k_i, k_{i+1} - 1]; inside a segment only regular vertices are passed, which never
// change the level-set components, so the part of the surface swept in segment i is a union
// of cylinders (strips at a boundary), one per Reeb arc piece.
//  1. A piece is (edge, segment) for every segment in which the edge is crossed. Union-find
//     joins the pieces of one cylinder: two edges crossed at the same half-rank in one face,
//     and the lower and upper edges of a regular vertex.
//  2. A critical vertex c = rank k_i ends the cylinders holding its lower edges (segment i-1)
//     and starts those holding its upper edges (segment i). A cylinder of segment i-1 that does
//     not end at c passes the level unchanged: it is chained to the cylinder of segment i that
//     holds the same edges (second union-find).
// Every chain then starts at one critical vertex and ends at one: a Reeb arc.
#include <algorithm>
#include <numeric>
#include <stdexcept>
#include <string>

#include "spectralpose/skeleton.hpp"
#include "spectralpose/union_find.hpp"

namespace spectralpose {

Reeb reeb_graph(const double* vertices, std::int64_t n, const std::int64_t* faces, std::int64_t m,
                const double* field) {
  return reeb_graph(make_halfedges(vertices, n, faces, m), field);
}

Reeb reeb_graph(const Halfedges& he, const double* field) {
  const std::int64_t n = he.n_vertices;
  const double* f = field;
  std::vector<std::int64_t> order(static_cast<std::size_t>(n)), rank(static_cast<std::size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::int64_t a, std::int64_t b) {
    return f[a] < f[b] || (f[a] == f[b] && a < b);
  });
  for (std::int64_t i = 0; i < n; ++i) rank[order[i]] = i;

  Reeb r;
  r.node_of_vertex.assign(static_cast<std::size_t>(n), -1);
  r.arc_of_vertex.assign(static_cast<std::size_t>(n), -1);
  if (n == 0) return r;

  // 1. critical vertices from the runs of lower / upper neighbours in the link
  std::vector<char> critical(static_cast<std::size_t>(n), 0);
  std::vector<std::int8_t> kind(static_cast<std::size_t>(n), kSaddle);
  std::vector<std::int64_t> multiplicity(static_cast<std::size_t>(n), 0);  // interior saddles
  for (std::int64_t v = 0; v < n; ++v) {
    const std::int64_t b = he.ring_offset[v], e = he.ring_offset[v + 1];
    if (b == e) {
      critical[v] = 1;
      kind[v] = kIsolated;
      continue;
    }
    std::int64_t lower_runs = 0, upper_runs = 0, n_lower = 0;
    bool prev = false;
    for (std::int64_t k = b; k < e; ++k) {
      const bool low = rank[he.to[he.ring[k]]] < rank[v];
      n_lower += low;
      const bool start = (k == b) ? true : (low != prev);
      if (start) (low ? lower_runs : upper_runs) += 1;
      prev = low;
    }
    if (!he.on_boundary[v] && e - b > 1) {  // cyclic link: first and last run may be one run
      const bool first = rank[he.to[he.ring[b]]] < rank[v];
      if (first == prev) (first ? lower_runs : upper_runs) -= 1;
    }
    if (n_lower == 0) {
      kind[v] = kMinimum;
    } else if (n_lower == e - b) {
      kind[v] = kMaximum;
    }
    critical[v] = !(lower_runs == 1 && upper_runs == 1);
    if (!he.on_boundary[v] && lower_runs > 1) multiplicity[v] = lower_runs - 1;
  }
  std::vector<std::int64_t> node_of_rank(static_cast<std::size_t>(n), -1);
  std::vector<std::int64_t> seg_of_rank(static_cast<std::size_t>(n));
  std::int64_t n_seg = 0;
  for (std::int64_t s = 0; s < n; ++s) {
    const std::int64_t v = order[s];
    if (critical[v] || s == 0) {
      node_of_rank[s] = static_cast<std::int64_t>(r.node_vertex.size());
      r.node_of_vertex[v] = node_of_rank[s];
      r.node_vertex.push_back(v);
      r.node_kind.push_back(kind[v]);
      ++n_seg;
    }
    seg_of_rank[s] = n_seg - 1;
  }

  // 2. pieces (edge, segment)
  const std::int64_t n_edges = he.n_halfedges() / 2;
  std::vector<std::int64_t> lo_rank(n_edges), hi_rank(n_edges), seg_lo(n_edges), offset(n_edges + 1);
  offset[0] = 0;
  for (std::int64_t e = 0; e < n_edges; ++e) {
    const std::int64_t a = he.to[2 * e], b = he.to[2 * e + 1];
    lo_rank[e] = std::min(rank[a], rank[b]);
    hi_rank[e] = std::max(rank[a], rank[b]);
    seg_lo[e] = seg_of_rank[lo_rank[e]];
    offset[e + 1] = offset[e] + seg_of_rank[hi_rank[e] - 1] - seg_lo[e] + 1;
  }
  const std::int64_t n_pieces = offset[n_edges];
  r.n_pieces = n_pieces;
  auto piece = [&](std::int64_t e, std::int64_t seg) { return offset[e] + seg - seg_lo[e]; };
  UnionFind uf(n_pieces);

  // faces: edges crossed at the same half-rank
  for (std::int64_t fc = 0; fc < he.n_faces; ++fc) {
    std::int64_t h[3];
    h[0] = he.face_halfedge[fc];
    h[1] = he.next[h[0]];
    h[2] = he.next[h[1]];
    // vertex opposite to... sort corners by rank: corner j = to[h[j]]; edge of h[j] joins
    // from(h[j]) = to[h[j-1]] and to[h[j]]
    std::int64_t vx[3] = {he.to[h[0]], he.to[h[1]], he.to[h[2]]};
    auto edge_between = [&](std::int64_t a, std::int64_t b) -> std::int64_t {
      for (int j = 0; j < 3; ++j) {
        const std::int64_t u = he.to[h[(j + 2) % 3]], w = he.to[h[j]];
        if ((u == a && w == b) || (u == b && w == a)) return h[j] >> 1;
      }
      throw std::logic_error("reeb_graph: internal error, face edge not found");
    };
    std::sort(vx, vx + 3, [&](std::int64_t a, std::int64_t b) { return rank[a] < rank[b]; });
    const std::int64_t exy = edge_between(vx[0], vx[1]), eyz = edge_between(vx[1], vx[2]),
                       exz = edge_between(vx[0], vx[2]);
    const std::int64_t x = rank[vx[0]], y = rank[vx[1]], z = rank[vx[2]];
    for (std::int64_t s = seg_of_rank[x]; s <= seg_of_rank[y - 1]; ++s)
      uf.unite(piece(exy, s), piece(exz, s));
    for (std::int64_t s = seg_of_rank[y]; s <= seg_of_rank[z - 1]; ++s)
      uf.unite(piece(eyz, s), piece(exz, s));
  }
  // regular vertices: lower edges continue as upper edges
  for (std::int64_t v = 0; v < n; ++v) {
    if (r.node_of_vertex[v] >= 0) continue;
    const std::int64_t s = seg_of_rank[rank[v]];
    std::int64_t first = -1;
    for (std::int64_t k = he.ring_offset[v]; k < he.ring_offset[v + 1]; ++k) {
      const std::int64_t p = piece(he.ring[k] >> 1, s);
      if (first < 0) {
        first = p;
      } else {
        uf.unite(first, p);
      }
    }
  }

  // 3. cylinders ending / starting at critical vertices
  std::vector<std::int64_t> root(static_cast<std::size_t>(n_pieces));
  for (std::int64_t p = 0; p < n_pieces; ++p) root[p] = uf.find(p);
  std::vector<std::int64_t> ends_at(static_cast<std::size_t>(n_pieces), -1),
      starts_at(static_cast<std::size_t>(n_pieces), -1);
  for (std::size_t c = 0; c < r.node_vertex.size(); ++c) {
    const std::int64_t v = r.node_vertex[c], k = rank[v];
    for (std::int64_t j = he.ring_offset[v]; j < he.ring_offset[v + 1]; ++j) {
      const std::int64_t e = he.ring[j] >> 1;
      if (hi_rank[e] == k) {
        ends_at[root[piece(e, seg_of_rank[k - 1])]] = static_cast<std::int64_t>(c);
      } else {
        starts_at[root[piece(e, seg_of_rank[k])]] = static_cast<std::int64_t>(c);
      }
    }
  }
  UnionFind chain(n_pieces);
  for (std::int64_t e = 0; e < n_edges; ++e) {
    for (std::int64_t p = offset[e]; p + 1 < offset[e + 1]; ++p) {
      if (ends_at[root[p]] < 0) chain.unite(root[p], root[p + 1]);
    }
  }
  std::vector<std::int64_t> arc_of(static_cast<std::size_t>(n_pieces), -1);
  for (std::int64_t p = 0; p < n_pieces; ++p) {
    if (root[p] != p || starts_at[p] < 0) continue;
    const std::int64_t c = chain.find(p);
    if (arc_of[c] >= 0) throw std::logic_error("reeb_graph: internal error, arc with two starts");
    arc_of[c] = static_cast<std::int64_t>(r.arc_lo.size());
    r.arc_lo.push_back(starts_at[p]);
    r.arc_hi.push_back(-1);
  }
  for (std::int64_t p = 0; p < n_pieces; ++p) {
    if (root[p] != p || ends_at[p] < 0) continue;
    const std::int64_t a = arc_of[chain.find(p)];
    if (a < 0 || r.arc_hi[a] >= 0) {
      throw std::logic_error("reeb_graph: internal error, arc end without a unique start");
    }
    r.arc_hi[a] = ends_at[p];
  }
  for (std::size_t a = 0; a < r.arc_hi.size(); ++a) {
    if (r.arc_hi[a] < 0) throw std::logic_error("reeb_graph: internal error, open arc");
  }
  // 4. a degenerate interior saddle of multiplicity mu unfolds into mu simple saddles (degree 3
  // each); with a arcs below and b above, (mu + 2 - a - b) / 2 cycles of the unfolded graph
  // collapse into the node
  std::vector<std::int64_t> degree(r.node_vertex.size(), 0);
  for (std::size_t a = 0; a < r.arc_lo.size(); ++a) {
    ++degree[r.arc_lo[a]];
    ++degree[r.arc_hi[a]];
  }
  r.node_loops.assign(r.node_vertex.size(), 0);
  for (std::size_t c = 0; c < r.node_vertex.size(); ++c) {
    const std::int64_t mu = multiplicity[r.node_vertex[c]];
    if (mu > 1) r.node_loops[c] = std::max<std::int64_t>(0, (mu + 2 - degree[c]) / 2);
  }
  for (std::int64_t v = 0; v < n; ++v) {
    if (r.node_of_vertex[v] >= 0) continue;
    const std::int64_t e = he.ring[he.ring_offset[v]] >> 1;
    r.arc_of_vertex[v] = arc_of[chain.find(root[piece(e, seg_of_rank[rank[v]])])];
  }
  return r;
}

}  // namespace spectralpose
