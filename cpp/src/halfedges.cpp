// Flat half-edge arrays built once from an OpenMesh TriMesh: the skeleton kernels walk these
// (cache-friendly int32 arrays) instead of OpenMesh handles in their inner loops.
#include <cmath>
#include <stdexcept>
#include <string>

#include "spectralpose/skeleton.hpp"
#include "spectralpose/topology.hpp"

namespace spectralpose {

void check_field(const double* field, std::int64_t size, std::int64_t n) {
  if (size != n) {
    throw std::invalid_argument("field: expected one value per vertex (got " +
                                std::to_string(size) + " values for " + std::to_string(n) +
                                " vertices); pass an (n,) array");
  }
  for (std::int64_t i = 0; i < n; ++i) {
    if (!std::isfinite(field[i])) {
      throw std::invalid_argument("field: value " + std::to_string(i) +
                                  " is not finite; pass a finite per-vertex field");
    }
  }
}

Halfedges make_halfedges(const double* vertices, std::int64_t n, const std::int64_t* faces,
                         std::int64_t m) {
  if (n > 0x3fffffff || m > 0x1fffffff) {
    throw std::invalid_argument("mesh: too large for the skeleton kernels (" + std::to_string(n) +
                                " vertices, " + std::to_string(m) + " faces); at most 2^30");
  }
  std::vector<std::int64_t> rejected;
  TriMesh mesh = build_trimesh(vertices, n, faces, m, &rejected);
  if (!rejected.empty()) {
    throw std::invalid_argument(
        "faces: " + std::to_string(rejected.size()) + " faces (first " +
        std::to_string(rejected.front()) +
        ") make a non-manifold edge or an inconsistent orientation; the skeleton needs an "
        "oriented manifold surface (repair the mesh or pass its largest clean component)");
  }
  for (auto v : mesh.vertices()) {
    if (!mesh.is_manifold(v)) {
      throw std::invalid_argument("faces: vertex " + std::to_string(v.idx()) +
                                  " is non-manifold (a bow-tie); split it before building the "
                                  "skeleton");
    }
  }
  Halfedges h;
  h.n_vertices = n;
  h.n_faces = static_cast<std::int64_t>(mesh.n_faces());
  const std::size_t nh = mesh.n_halfedges();
  h.to.resize(nh);
  h.next.resize(nh);
  h.face.resize(nh);
  for (std::size_t i = 0; i < nh; ++i) {
    const TriMesh::HalfedgeHandle hh(static_cast<int>(i));
    h.to[i] = mesh.to_vertex_handle(hh).idx();
    h.next[i] = mesh.next_halfedge_handle(hh).idx();
    const auto fh = mesh.face_handle(hh);
    h.face[i] = fh.is_valid() ? fh.idx() : -1;
  }
  h.face_halfedge.resize(mesh.n_faces());
  for (auto fh : mesh.faces()) h.face_halfedge[fh.idx()] = mesh.halfedge_handle(fh).idx();

  // one-rings: rotate h -> next(opp(h)); a boundary vertex starts at its boundary out-edge
  h.ring_offset.assign(static_cast<std::size_t>(n) + 1, 0);
  h.on_boundary.assign(static_cast<std::size_t>(n), 0);
  h.ring.reserve(nh);
  for (std::int64_t v = 0; v < n; ++v) {
    const TriMesh::VertexHandle vh(static_cast<int>(v));
    h.ring_offset[v] = static_cast<std::int64_t>(h.ring.size());
    if (mesh.is_isolated(vh)) continue;
    int start = mesh.halfedge_handle(vh).idx();
    for (auto oh : mesh.voh_range(vh)) {
      if (!oh.is_valid()) break;
      if (h.face[oh.idx()] < 0) {
        start = oh.idx();
        h.on_boundary[v] = 1;
        break;
      }
    }
    int cur = start;
    std::size_t steps = 0;
    do {
      h.ring.push_back(cur);
      cur = h.next[cur ^ 1];
    } while (cur != start && ++steps < nh);
  }
  h.ring_offset[n] = static_cast<std::int64_t>(h.ring.size());
  return h;
}

}  // namespace spectralpose
