// compliant._native: the control cycle of compliant.control, compiled.
//
// One Pinocchio pass per cycle (the same algorithms as compliant.control.terms,
// through Pinocchio's C++ templates instead of its Python bindings) and the
// control laws of thesis chapter 3 written out over Eigen fixed-size types.
// The Python classes in compliant.control are the reference: every kernel
// here has a Python twin, and tests/test_native.py checks they agree to
// rounding for every scheme, compensation term and frame option.
//
// What is here and what is not:
//   * Terms     : ModelTerms (mode "task": computeAllTerms + tip frame),
//                 JointTerms (mode "joint": crba + nonLinearEffects + gravity),
//                 gravity only (mode "gravity"), and mode "pose" (kinematics,
//                 joint Jacobians, tip pose, J and gravity: task PID). The spring tool's d_e(f)
//                 (corrected eq. 2.27) from coefficients handed over by Python.
//   * Comp      : h_hat of compensation.py: gravity, Coriolis, +J^T f_e, the
//                 smooth friction model (tanh), the joint-2 balancer.
//   * kernels   : joint PID (3.1), joint and task computed torque, task PID
//                 (3.2), explicit force (3.3), hybrid (3.4-3.6), impedance
//                 (3.11), parallel (3.12-3.16).
//   * The orientation error is the XYZ Euler one (eq. 2.10) or the rotation
//     vector. Euler-set switching near gimbal lock is not here: a kernel
//     returns None when the XYZ set is near its singularity (or another set is
//     in use) and the Python step takes that cycle (same state, same result).
//
// Memory: every output of Terms lives in a NumPy array allocated by the Python
// side and handed over at construction (Eigen::Map onto its buffer), so the
// Python attributes T.M, T.J, T.p ... are plain arrays that cost nothing to read.
//
// The module is built from three units compiled in parallel (control.hpp says which holds what):
// control_terms.cpp (Terms, the only one with Pinocchio), control_laws.cpp (Comp and the kernels)
// and this one (the module, Terms' bindings, the Kalman step).

#include "control.hpp"

// KalmanVelocity.step (sensors/filters.py) on its own arrays: x (k, n) rows q, qd(, qdd), steady gains K
// (k, n), encoder angles z (n,). Predict x <- F x over `periods` periods (the missed ones without an
// update), then update x += K (z - q); the same operations in the same order as the NumPy lines.
void kalman_step(py::handle x_h, py::handle K_h, py::handle z_h, double T, double half_T2, int periods, bool ca) {
  static PyObject* const wx = PyUnicode_InternFromString("KalmanVelocity.x");
  static PyObject* const wK = PyUnicode_InternFromString("KalmanVelocity.K");
  static PyObject* const wz = PyUnicode_InternFromString("z");
  const auto* xa = py::detail::array_proxy(x_h.ptr());
  if (!py::detail::npy_api::get().PyArray_Check_(x_h.ptr()) || xa->nd != 2)
    throw py::type_error("compiled Kalman step: x must be a 2-D NumPy array");
  const py::ssize_t k = xa->dimensions[0], n = xa->dimensions[1];
  if (k != (ca ? 3 : 2)) throw py::value_error("compiled Kalman step: x must have 3 rows (ca) or 2 (cv)");
  double* x = data_of(x_h, 2, k, n, 'C', true, wx);
  const double* K = data_of(K_h, 2, k, n, 'C', false, wK);
  const auto* za = array_of(z_h, 1, n, 0, 'A', false, wz);
  double* q = x;
  double* qd = x + n;
  for (int p = 0; p < (periods > 1 ? periods : 1); ++p) {  // as the Python: at least one prediction
    if (ca) {
      double* qdd = x + 2 * n;
      for (py::ssize_t j = 0; j < n; ++j) {
        const double dq = qd[j] * T, dqd = qdd[j] * T;  // (q, qd) += (qd, qdd) T from the old values
        q[j] += dq;
        qd[j] += dqd;
        q[j] += qdd[j] * half_T2;
      }
    } else {
      for (py::ssize_t j = 0; j < n; ++j) q[j] += qd[j] * T;
    }
  }
  for (py::ssize_t j = 0; j < n; ++j) {
    const double nu = at(za, j) - q[j];
    for (py::ssize_t r = 0; r < k; ++r) x[r * n + j] += K[r * n + j] * nu;
  }
}

PYBIND11_MODULE(_native, m) {
  m.doc() = "The compiled control cycle of compliant.control (see native/control.cpp).";
  m.def("kalman_step", &kalman_step, py::arg("x"), py::arg("K"), py::arg("z"), py::arg("T"), py::arg("half_T2"),
        py::arg("periods"), py::arg("ca"));
  using V6 = Eigen::Ref<const Vec6>;

  py::class_<Terms>(m, "Terms", py::dynamic_attr())
      .def(py::init<const py::list&, const py::list&, CRefV, const Vec3&, int, int, double, double, py::dict,
                    py::object, py::object>())
      .def("_update",
           [](Terms& T, const CRefV& q, const CRefV& qd, py::object f_e) {
             if (f_e.is_none() || !T.spring_on()) {  // f_e only sets the spring tool's length, as in ModelTerms
               T.update(q, qd, nullptr);
             } else {
               static PyObject* const what = PyUnicode_InternFromString("f_e");
               const auto* a = array_of(f_e, 1, 6, 0, 'A', false, what);
               Vec6 f;
               for (int i = 0; i < 6; ++i) f[i] = at(a, i);
               T.update(q, qd, &f);
             }
           })
      .def("solve_J", [](Terms& T, const V6& b) { return Vec(T.solve_J(b)); })
      .def("M_times",
           [](const Terms& T, const CRefV& y, py::object add) {
             Vec out = T.M_times(y);
             if (!add.is_none()) out += add.cast<CRefV>();
             return out;
           },
           py::arg("y"), py::arg("add") = py::none())
      .def("_frame_pose", &Terms::frame_pose)
      .def_readonly("singular", &Terms::singular)
      .def_property_readonly("n", &Terms::n);
  bind_laws(m);
}
