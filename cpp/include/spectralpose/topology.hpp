// Combinatorial topology of a triangle mesh, computed on an OpenMesh TriMesh.
#pragma once

#include <cstdint>
#include <vector>

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

namespace spectralpose {

using TriMesh = OpenMesh::TriMesh_ArrayKernelT<>;

// Builds an OpenMesh TriMesh from row-major arrays (n x 3 doubles, m x 3 indices).
// Faces OpenMesh cannot represent (non-manifold edge, inconsistent orientation, complex vertex)
// are skipped; their indices are appended to `rejected` when it is not null.
// Throws std::invalid_argument on a negative size or an index outside [0, n).
TriMesh build_trimesh(const double* vertices, std::int64_t n, const std::int64_t* faces,
                      std::int64_t m, std::vector<std::int64_t>* rejected);

struct TopologyReport {
  std::int64_t n_vertices = 0;
  std::int64_t n_faces = 0;
  std::int64_t n_edges = 0;                // undirected edges of the input faces
  std::int64_t n_boundary_edges = 0;       // edges with exactly one face
  std::int64_t n_nonmanifold_edges = 0;    // edges with more than two faces
  std::int64_t n_boundary_loops = 0;       // boundary half-edge cycles of the OpenMesh mesh
  std::int64_t n_nonmanifold_vertices = 0; // OpenMesh vertices that are not manifold
  std::int64_t n_unreferenced_vertices = 0;
  std::int64_t n_rejected_faces = 0;       // faces OpenMesh refused (see build_trimesh)
  std::int64_t n_components = 0;
  std::int64_t euler_characteristic = 0;
  // per component, numbered by their first face in input order
  std::vector<std::int64_t> component_n_faces;
  std::vector<std::int64_t> component_euler;
  std::vector<std::int64_t> component_boundary_loops;
  std::vector<std::int64_t> component_genus;
};

TopologyReport topology(const double* vertices, std::int64_t n, const std::int64_t* faces,
                        std::int64_t m);

}  // namespace spectralpose
