// The only translation unit that includes pybind11: spectralpose._core.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <OpenMesh/Core/System/omstream.hh>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "spectralpose/skeleton.hpp"
#include "spectralpose/topology.hpp"

namespace py = pybind11;
using Vertices = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Faces = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>;
using Field = py::array_t<double, py::array::c_style | py::array::forcecast>;

namespace {

void check_shape(const py::array& a, const char* name) {
  if (a.ndim() != 2 || a.shape(1) != 3) {
    throw std::invalid_argument(std::string(name) + ": expected shape (k, 3)");
  }
}

py::dict topology(const Vertices& vertices, const Faces& faces) {
  check_shape(vertices, "vertices");
  check_shape(faces, "faces");
  const double* v = vertices.data();
  const std::int64_t* f = faces.data();
  const std::int64_t n = vertices.shape(0), m = faces.shape(0);
  spectralpose::TopologyReport r;
  {
    py::gil_scoped_release release;
    r = spectralpose::topology(v, n, f, m);
  }
  py::dict d;
  d["n_vertices"] = r.n_vertices;
  d["n_faces"] = r.n_faces;
  d["n_edges"] = r.n_edges;
  d["n_boundary_edges"] = r.n_boundary_edges;
  d["n_boundary_loops"] = r.n_boundary_loops;
  d["n_nonmanifold_edges"] = r.n_nonmanifold_edges;
  d["n_nonmanifold_vertices"] = r.n_nonmanifold_vertices;
  d["n_unreferenced_vertices"] = r.n_unreferenced_vertices;
  d["n_rejected_faces"] = r.n_rejected_faces;
  d["n_components"] = r.n_components;
  d["euler_characteristic"] = r.euler_characteristic;
  d["component_n_faces"] = r.component_n_faces;
  d["component_euler"] = r.component_euler;
  d["component_boundary_loops"] = r.component_boundary_loops;
  d["component_genus"] = r.component_genus;
  return d;
}

void check_field_shape(const py::array& a) {
  if (a.ndim() != 1) throw std::invalid_argument("field: expected shape (n,)");
}

template <typename T>
py::array_t<T> to_array(const std::vector<T>& v, std::int64_t cols = 0) {
  if (cols > 0) {
    py::array_t<T> out({static_cast<py::ssize_t>(v.size() / cols), static_cast<py::ssize_t>(cols)});
    std::copy(v.begin(), v.end(), out.mutable_data());
    return out;
  }
  py::array_t<T> out(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), out.mutable_data());
  return out;
}

py::dict contours_dict(const spectralpose::Contours& c) {
  std::vector<std::int64_t> edges(2 * c.t.size());
  for (std::size_t k = 0; k < c.t.size(); ++k) {
    edges[2 * k] = c.edge_a[k];
    edges[2 * k + 1] = c.edge_b[k];
  }
  py::dict d;
  d["edges"] = to_array(edges, 2);
  d["t"] = to_array(c.t);
  d["points"] = to_array(c.points, 3);
  d["offsets"] = to_array(c.offsets);
  std::vector<bool> closed(c.closed.begin(), c.closed.end());
  py::array_t<bool> cl(static_cast<py::ssize_t>(closed.size()));
  for (std::size_t k = 0; k < closed.size(); ++k) cl.mutable_data()[k] = closed[k];
  d["closed"] = cl;
  return d;
}

py::dict reeb_dict(const spectralpose::Reeb& r) {
  std::vector<std::int64_t> arcs(2 * r.arc_lo.size());
  for (std::size_t a = 0; a < r.arc_lo.size(); ++a) {
    arcs[2 * a] = r.arc_lo[a];
    arcs[2 * a + 1] = r.arc_hi[a];
  }
  py::dict d;
  d["node_vertex"] = to_array(r.node_vertex);
  d["node_kind"] = to_array(r.node_kind);
  d["arcs"] = to_array(arcs, 2);
  d["arc_of_vertex"] = to_array(r.arc_of_vertex);
  d["node_of_vertex"] = to_array(r.node_of_vertex);
  d["node_loops"] = to_array(r.node_loops);
  d["n_pieces"] = r.n_pieces;
  return d;
}

// The half-edge arrays of one mesh, built once (OpenMesh) and reused by every kernel call: a
// stateful object because that precomputation dominates a single contour (~4 ms of 4.3 ms at
// 10k vertices). Holds a copy of the vertex positions.
class HalfedgeMesh {
 public:
  HalfedgeMesh(const Vertices& vertices, const Faces& faces) {
    check_shape(vertices, "vertices");
    check_shape(faces, "faces");
    const std::int64_t n = vertices.shape(0), m = faces.shape(0);
    const double* v = vertices.data();
    const std::int64_t* f = faces.data();
    py::gil_scoped_release release;
    he_ = spectralpose::make_halfedges(v, n, f, m);
    vertices_.assign(v, v + 3 * n);
  }
  std::int64_t n_vertices() const { return he_.n_vertices; }
  // (k, 2) int64 boundary edges (from, to), following the boundary
  py::array_t<std::int64_t> boundary_edges() const {
    std::vector<std::int64_t> out;
    for (std::int64_t h = 0; h < he_.n_halfedges(); ++h) {
      if (he_.face[h] >= 0) continue;
      out.push_back(he_.to[h ^ 1]);
      out.push_back(he_.to[h]);
    }
    py::array_t<std::int64_t> a({static_cast<py::ssize_t>(out.size() / 2), py::ssize_t{2}});
    std::copy(out.begin(), out.end(), a.mutable_data());
    return a;
  }
  std::int64_t n_faces() const { return he_.n_faces; }

  py::dict iso_contours(const Field& field, double level) const {
    const double* s = check(field);
    spectralpose::Contours c;
    {
      py::gil_scoped_release release;
      c = spectralpose::iso_contours(he_, vertices_.data(), s, level);
    }
    return contours_dict(c);
  }
  py::list iso_contours_levels(const Field& field, const Field& levels) const {
    const double* s = check(field);
    if (levels.ndim() != 1) throw std::invalid_argument("levels: expected shape (k,)");
    const double* l = levels.data();
    const std::int64_t k = levels.shape(0);
    for (std::int64_t i = 0; i < k; ++i) {
      if (!std::isfinite(l[i])) throw std::invalid_argument("levels: must be finite");
    }
    std::vector<spectralpose::Contours> cs(static_cast<std::size_t>(k));
    {
      py::gil_scoped_release release;
      for (std::int64_t i = 0; i < k; ++i) {
        cs[i] = spectralpose::iso_contours(he_, vertices_.data(), s, l[i]);
      }
    }
    py::list out;
    for (const auto& c : cs) out.append(contours_dict(c));
    return out;
  }
  py::array_t<double> shrink(const Field& field, std::int64_t iterations, int threads) const {
    const double* s = check(field);
    std::vector<double> out;
    {
      py::gil_scoped_release release;
      out = spectralpose::shrink(he_, vertices_.data(), s, iterations, threads);
    }
    return to_array(out, 3);
  }
  py::dict reeb_graph(const Field& field) const {
    const double* s = check(field);
    spectralpose::Reeb r;
    {
      py::gil_scoped_release release;
      r = spectralpose::reeb_graph(he_, s);
    }
    return reeb_dict(r);
  }

 private:
  const double* check(const Field& field) const {
    check_field_shape(field);
    const double* s = field.data();
    spectralpose::check_field(s, field.shape(0), he_.n_vertices);
    return s;
  }
  spectralpose::Halfedges he_;
  std::vector<double> vertices_;
};

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "spectralpose C++ kernels (OpenMesh): topology, iso-contours, shrinking, Reeb graph";
  // OpenMesh prints one line per refused face; the kernels count those faces instead.
  omerr().disable();
  omout().disable();
  omlog().disable();
  m.def("topology", &topology, py::arg("vertices"), py::arg("faces"),
        "Topology report of a triangle mesh built as an OpenMesh TriMesh (raw dict).");
  py::class_<HalfedgeMesh>(m, "HalfedgeMesh",
                           "Half-edge arrays of one mesh built once (OpenMesh), reused by the "
                           "skeleton kernels.")
      .def(py::init<const Vertices&, const Faces&>(), py::arg("vertices"), py::arg("faces"))
      .def_property_readonly("n_vertices", &HalfedgeMesh::n_vertices)
      .def_property_readonly("n_faces", &HalfedgeMesh::n_faces)
      .def("boundary_edges", &HalfedgeMesh::boundary_edges)
      .def("iso_contours", &HalfedgeMesh::iso_contours, py::arg("field"), py::arg("level"))
      .def("iso_contours_levels", &HalfedgeMesh::iso_contours_levels, py::arg("field"),
           py::arg("levels"))
      .def("shrink", &HalfedgeMesh::shrink, py::arg("field"), py::arg("iterations"),
           py::arg("threads") = 1)
      .def("reeb_graph", &HalfedgeMesh::reeb_graph, py::arg("field"));
#ifdef SPECTRALPOSE_VERSION
  m.attr("__version__") = SPECTRALPOSE_VERSION;
#endif
}
