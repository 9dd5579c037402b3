// Skeleton kernels over a scalar field on a triangle mesh (paper Section 6): iso-contours,
// iso-contour shrinking (Section 6.1) and the Reeb graph (Pascucci et al. 2007's output).
//
// Conventions shared by all three kernels:
// * vertices are totally ordered by key(v) = (f[v], v) (simulation of simplicity): ties in f are
//   broken by the vertex index, so no two vertices are ever "at the same level";
// * for a level c, a vertex is "above" when f[v] >= c (a vertex exactly at the level counts as
//   above, consistently), so a crossing of edge (a, b) with a below and b above has
//   t = (c - f[a]) / (f[b] - f[a]) in (0, 1] and position (1 - t) V[a] + t V[b];
// * inside a face the contour runs from the crossing on the half-edge that goes below -> above
//   to the one that goes above -> below (face orientation), so every polyline has a direction.
// Every kernel rejects bad input with std::invalid_argument and runs in bounded loops.
#pragma once

#include <cstdint>
#include <vector>

namespace spectralpose {

// Flat half-edge arrays of an OpenMesh TriMesh built from the input arrays (half-edge h and
// h ^ 1 are opposite; face[h] = -1 on the boundary). Built by make_halfedges, which throws
// std::invalid_argument when OpenMesh refuses a face (non-manifold edge, inconsistent
// orientation) or a vertex is non-manifold, since contours would then be ill-defined.
struct Halfedges {
  std::int64_t n_vertices = 0;
  std::int64_t n_faces = 0;
  std::vector<std::int32_t> to;    // target vertex of each half-edge
  std::vector<std::int32_t> next;  // next half-edge in its face (boundary: next on the boundary)
  std::vector<std::int32_t> face;  // face of each half-edge, -1 on the boundary
  std::vector<std::int32_t> face_halfedge;  // one half-edge of each face
  // one-ring of each vertex: outgoing half-edges in rotation order, CSR layout; for a boundary
  // vertex the ring starts at its boundary outgoing half-edge (so the link is a path)
  std::vector<std::int64_t> ring_offset;
  std::vector<std::int32_t> ring;
  std::vector<char> on_boundary;  // per vertex
  std::int64_t n_halfedges() const { return static_cast<std::int64_t>(to.size()); }
};

Halfedges make_halfedges(const double* vertices, std::int64_t n, const std::int64_t* faces,
                         std::int64_t m);

// Checks a per-vertex field: length n, all finite. Throws std::invalid_argument otherwise.
void check_field(const double* field, std::int64_t size, std::int64_t n);

struct Contours {
  // crossing k lies on edge (edge_a[k], edge_b[k]) (a below, b above) at parameter t[k]
  std::vector<std::int64_t> edge_a, edge_b;
  std::vector<double> t;
  std::vector<double> points;  // 3 per crossing
  // polyline p is crossings offsets[p] .. offsets[p+1]-1; closed loops do not repeat the first
  std::vector<std::int64_t> offsets{0};
  std::vector<char> closed;
};

// Iso-contours of `field` at `level` (see the conventions above). Polylines are canonical:
// a loop starts at its lexicographically smallest edge (a, b); a chain starts where it enters
// from the boundary; polylines are sorted by their smallest edge.
Contours iso_contours(const double* vertices, std::int64_t n, const std::int64_t* faces,
                      std::int64_t m, const double* field, double level);
// Same, over half-edges built once (`vertices` and `field` hold he.n_vertices rows).
Contours iso_contours(const Halfedges& he, const double* vertices, const double* field,
                      double level);

// Iso-contour shrinking (Section 6.1): every vertex v moves to the length-weighted centroid of
// the contour components at its own level that pass through it, i.e. the level set
// {key < key(v)} | {key >= key(v)} (v above), components that contain a crossing on an edge
// from v to a lower neighbour. A local minimum or maximum (zero-length contour) stays put.
// Each of the `iterations` rounds uses the positions of the previous round (Jacobi). Returns
// n x 3 positions, row-major.
// The vertices of one round are split into `threads` contiguous ranges traced in parallel
// (threads <= 0: the hardware concurrency, at most 16); every vertex's arithmetic is the same
// whatever the split, so the result does not depend on it.
std::vector<double> shrink(const double* vertices, std::int64_t n, const std::int64_t* faces,
                           std::int64_t m, const double* field, std::int64_t iterations,
                           int threads = 1);
std::vector<double> shrink(const Halfedges& he, const double* vertices, const double* field,
                           std::int64_t iterations, int threads = 1);

// Node kinds of the Reeb graph kernel.
enum ReebKind : std::int8_t { kMinimum = 0, kMaximum = 1, kSaddle = 2, kIsolated = 3 };

struct Reeb {
  std::vector<std::int64_t> node_vertex;  // critical vertices, increasing key
  std::vector<std::int8_t> node_kind;
  std::vector<std::int64_t> arc_lo, arc_hi;  // node indices; arc goes up from lo to hi
  std::vector<std::int64_t> arc_of_vertex;   // -1 for critical vertices
  std::vector<std::int64_t> node_of_vertex;  // -1 for regular vertices
  // cycles of the Morse unfolding hidden in a degenerate (monkey) interior saddle: with
  // multiplicity mu (lower runs - 1) and degree d, (mu + 2 - d) / 2; 0 for simple nodes
  std::vector<std::int64_t> node_loops;
  std::int64_t n_pieces = 0;                 // work measure (edge x segment pieces)
};

// Reeb graph of the piecewise-linear `field` (key order above). Critical vertices are those
// whose link is not exactly one lower and one upper run (interior or boundary); their nodes are
// all reported (a boundary vertex can be critical with one arc down and one up). The surface
// between consecutive critical levels falls into cylinders that are found with a union-find
// over (edge, segment) pieces, then chained across critical levels where the contour does not
// touch the critical vertex. O(n log n + P alpha(P)) with P the pieces (edges times the
// critical levels they span).
Reeb reeb_graph(const double* vertices, std::int64_t n, const std::int64_t* faces, std::int64_t m,
                const double* field);
Reeb reeb_graph(const Halfedges& he, const double* field);

}  // namespace spectralpose
