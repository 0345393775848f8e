// Python bindings of the native core (suture._native): one bind_<stage> function per pipeline stage
// (bind_*.cpp), the helpers they share in bindings.hpp.
#include "bindings.hpp"
#include "errors.hpp"

NB_MODULE(_native, m) {
  m.doc() = "suture native core: tinygltf I/O and kernels";
  nanobind::exception<suture::FormatError>(m, "FormatError", PyExc_ValueError);
  suture::bind_io(m);
  suture::bind_core(m);
  suture::bind_seams(m);
  suture::bind_cages(m);
  suture::bind_render(m);
  suture::bind_cluster(m);
}
