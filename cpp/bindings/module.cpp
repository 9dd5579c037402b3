// The only translation unit that includes pybind11: spectralpose._core.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <OpenMesh/Core/System/omstream.hh>
#include <stdexcept>

#include "spectralpose/topology.hpp"

namespace py = pybind11;
using Vertices = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Faces = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>;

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

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "spectralpose C++ kernels (OpenMesh): topology; later iso-contours, shrinking, Reeb";
  // OpenMesh prints one line per refused face; the kernels count those faces instead.
  omerr().disable();
  omout().disable();
  omlog().disable();
  m.def("topology", &topology, py::arg("vertices"), py::arg("faces"),
        "Topology report of a triangle mesh built as an OpenMesh TriMesh (raw dict).");
#ifdef SPECTRALPOSE_VERSION
  m.attr("__version__") = SPECTRALPOSE_VERSION;
#endif
}
