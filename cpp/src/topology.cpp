#include "spectralpose/union_find.hpp"
#include "spectralpose/topology.hpp"

#include <algorithm>
#include <numeric>
#include <stdexcept>
#include <string>
#include <utility>

namespace spectralpose {
namespace {

void check_arrays(std::int64_t n, const std::int64_t* faces, std::int64_t m) {
  if (n < 0 || m < 0) throw std::invalid_argument("topology: negative array size");
  for (std::int64_t i = 0; i < 3 * m; ++i) {
    if (faces[i] < 0 || faces[i] >= n) {
      throw std::invalid_argument("faces: vertex index " + std::to_string(faces[i]) +
                                  " of face " + std::to_string(i / 3) + " is outside [0, " +
                                  std::to_string(n) + ")");
    }
  }
}

}  // namespace

TriMesh build_trimesh(const double* vertices, std::int64_t n, const std::int64_t* faces,
                      std::int64_t m, std::vector<std::int64_t>* rejected) {
  check_arrays(n, faces, m);
  TriMesh mesh;
  mesh.reserve(static_cast<std::size_t>(n), static_cast<std::size_t>(3 * m / 2 + 3),
               static_cast<std::size_t>(m));
  std::vector<TriMesh::VertexHandle> vh(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) {
    vh[i] = mesh.add_vertex(
        TriMesh::Point(vertices[3 * i], vertices[3 * i + 1], vertices[3 * i + 2]));
  }
  for (std::int64_t t = 0; t < m; ++t) {
    const std::int64_t a = faces[3 * t], b = faces[3 * t + 1], c = faces[3 * t + 2];
    TriMesh::FaceHandle fh;
    if (a != b && b != c && a != c) fh = mesh.add_face(vh[a], vh[b], vh[c]);
    if (!fh.is_valid() && rejected != nullptr) rejected->push_back(t);
  }
  return mesh;
}

TopologyReport topology(const double* vertices, std::int64_t n, const std::int64_t* faces,
                        std::int64_t m) {
  std::vector<std::int64_t> rejected;
  TriMesh mesh = build_trimesh(vertices, n, faces, m, &rejected);

  TopologyReport r;
  r.n_vertices = n;
  r.n_faces = m;
  r.n_rejected_faces = static_cast<std::int64_t>(rejected.size());

  // Edge counts from the input faces themselves: OpenMesh cannot hold non-manifold edges.
  std::vector<std::pair<std::int64_t, std::int64_t>> edges;
  edges.reserve(static_cast<std::size_t>(3 * m));
  for (std::int64_t t = 0; t < m; ++t) {
    for (int j = 0; j < 3; ++j) {
      std::int64_t a = faces[3 * t + j], b = faces[3 * t + (j + 1) % 3];
      if (a > b) std::swap(a, b);
      edges.emplace_back(a, b);
    }
  }
  std::sort(edges.begin(), edges.end());
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i;
    while (j < edges.size() && edges[j] == edges[i]) ++j;
    const std::size_t count = j - i;
    ++r.n_edges;
    if (count == 1) ++r.n_boundary_edges;
    if (count > 2) ++r.n_nonmanifold_edges;
    i = j;
  }

  // Components: union-find over the edges of the accepted faces (vertex-connected).
  UnionFind uf(n);
  for (auto eh : mesh.edges()) {
    const auto h = mesh.halfedge_handle(eh, 0);
    uf.unite(mesh.from_vertex_handle(h).idx(), mesh.to_vertex_handle(h).idx());
  }
  std::vector<std::int64_t> comp_of_root(static_cast<std::size_t>(n), -1);
  std::vector<std::int64_t> face_comp(static_cast<std::size_t>(mesh.n_faces()), -1);
  for (auto fh : mesh.faces()) {  // faces are stored in input order (minus rejected ones)
    const std::int64_t root = uf.find(mesh.to_vertex_handle(mesh.halfedge_handle(fh)).idx());
    if (comp_of_root[root] < 0) comp_of_root[root] = r.n_components++;
    face_comp[fh.idx()] = comp_of_root[root];
  }
  const auto nc = static_cast<std::size_t>(r.n_components);
  std::vector<std::int64_t> cv(nc, 0), ce(nc, 0), cf(nc, 0), cl(nc, 0);
  for (auto v : mesh.vertices()) {
    if (mesh.is_isolated(v)) {
      ++r.n_unreferenced_vertices;
      continue;
    }
    ++cv[comp_of_root[uf.find(v.idx())]];
    if (!mesh.is_manifold(v)) ++r.n_nonmanifold_vertices;
  }
  for (auto eh : mesh.edges()) {
    ++ce[comp_of_root[uf.find(mesh.from_vertex_handle(mesh.halfedge_handle(eh, 0)).idx())]];
  }
  for (auto fh : mesh.faces()) ++cf[face_comp[fh.idx()]];

  // Boundary loops: walk each boundary half-edge cycle once. A cycle can never be longer
  // than the number of half-edges, which bounds the walk even on corrupt connectivity.
  std::vector<char> seen(mesh.n_halfedges(), 0);
  const std::size_t max_steps = mesh.n_halfedges();
  for (auto h : mesh.halfedges()) {
    if (!mesh.is_boundary(h) || seen[h.idx()]) continue;
    auto cur = h;
    std::size_t steps = 0;
    do {
      seen[cur.idx()] = 1;
      cur = mesh.next_halfedge_handle(cur);
    } while (cur != h && ++steps <= max_steps);
    ++r.n_boundary_loops;
    ++cl[comp_of_root[uf.find(mesh.from_vertex_handle(h).idx())]];
  }

  // Isolated vertices of rejected faces would count as unreferenced: count them as referenced
  // (they are referenced by the input even if OpenMesh could not attach the face).
  if (!rejected.empty()) {
    std::vector<char> referenced(static_cast<std::size_t>(n), 0);
    for (std::int64_t i = 0; i < 3 * m; ++i) referenced[faces[i]] = 1;
    r.n_unreferenced_vertices =
        n - std::count(referenced.begin(), referenced.end(), static_cast<char>(1));
  }

  for (std::size_t c = 0; c < nc; ++c) {
    const std::int64_t chi = cv[c] - ce[c] + cf[c];
    r.component_n_faces.push_back(cf[c]);
    r.component_euler.push_back(chi);
    r.component_boundary_loops.push_back(cl[c]);
    r.component_genus.push_back((2 - chi - cl[c]) / 2);
    r.euler_characteristic += chi;
  }
  return r;
}

}  // namespace spectralpose
