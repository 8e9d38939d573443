// compliant._native: what its three translation units share (see control.cpp for what the module holds).
//
//   control_terms.cpp  Terms: the model terms through Pinocchio (the only unit that includes Pinocchio)
//   control_laws.cpp   Comp (h_hat) and the control-law kernels, their bindings
//   control.cpp        the module: Terms' bindings, the Kalman step
//
// Split so that the units compile in parallel (setup.py) and only one of them instantiates Pinocchio's
// templates; Terms keeps its Pinocchio model and data behind a pointer (Terms::Pin) for that reason.
// That unit was ~95 % of the module's compile time; its model type has a joint collection of the joints
// Terms accepts (ArmJointsTpl), which halves it.
#pragma once

#include <Eigen/Core>

#include <pybind11/pybind11.h>
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace py = pybind11;

using Vec = Eigen::VectorXd;
// hot-path joint vectors: dynamic size up to kMaxJoints, stored inline (no heap allocation per cycle);
// Terms refuses larger models, so no VecN can overflow (NDEBUG removes Eigen's own size checks)
constexpr Eigen::Index kMaxJoints = 12;
using VecN = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxJoints, 1>;
using Vec3 = Eigen::Vector3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat3 = Eigen::Matrix3d;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using RMat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
using RMat4 = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;
using RMat6 = Eigen::Matrix<double, 6, 6, Eigen::RowMajor>;
using CRefV = Eigen::Ref<const Vec>;
using RefV = Eigen::Ref<Vec>;


inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kTwoPi = 2.0 * kPi;

// Python's (a + pi) % (2 pi) - pi: floored modulo, result in [-pi, pi).
inline double wrap(double a) {
  double x = std::fmod(a + kPi, kTwoPi);
  if (x != 0.0 && x < 0.0) x += kTwoPi;
  return x - kPi;
}

// ---- fast reads of the hot loop's NumPy arrays (no conversion, no new objects): a controller step
// reads ~12 small arrays, and pybind11's Eigen::Ref caster costs ~0.25 us each.
inline PyObject* name(const char* s) { return PyUnicode_InternFromString(s); }

struct Names {
  PyObject *q, *qd, *f_e, *p, *R, *v, *a, *f_d, *S, *R_WC, *qdd, *i_q, *i_x, *i_f, *euler_seq, *k;
  Names()
      : q(name("q")), qd(name("qd")), f_e(name("f_e")), p(name("p")), R(name("R")), v(name("v")), a(name("a")),
        f_d(name("f_d")), S(name("S")), R_WC(name("R_WC")), qdd(name("qdd")), i_q(name("i_q")), i_x(name("i_x")),
        i_f(name("i_f")), euler_seq(name("euler_seq")), k(name("k")) {}
};
inline const Names& N() {
  static const Names n;
  return n;
}

// obj.<attr>, a new reference (error if absent)
inline py::object get(py::handle obj, PyObject* attr) {
  PyObject* o = PyObject_GetAttr(obj.ptr(), attr);
  if (o == nullptr) throw py::error_already_set();
  return py::reinterpret_steal<py::object>(o);
}

// The float64 array behind h, checked: nd dimensions (d0,) or (d0, d1); `order` 'C' or 'F' contiguous, or 'A'
// for any strides (read element by element with at()).
inline const py::detail::PyArray_Proxy* array_of(py::handle h, int nd, py::ssize_t d0, py::ssize_t d1, char order,
                                                 bool write, PyObject* what) {
  const auto& api = py::detail::npy_api::get();
  if (!api.PyArray_Check_(h.ptr())) {
    throw py::type_error(std::string("compiled control: ") + py::str(what).cast<std::string>() + " must be a NumPy array");
  }
  const auto* a = py::detail::array_proxy(h.ptr());
  const auto* d = py::detail::array_descriptor_proxy(a->descr);
  constexpr int kAligned = 0x0100;  // NPY_ARRAY_ALIGNED
  const int layout = order == 'C'   ? py::detail::npy_api::NPY_ARRAY_C_CONTIGUOUS_
                     : order == 'F' ? py::detail::npy_api::NPY_ARRAY_F_CONTIGUOUS_
                                    : 0;
  const bool contiguous = layout == 0 || (a->flags & layout);
  const bool ok = d->type_num == py::detail::npy_api::NPY_DOUBLE_ && d->byteorder != '>' && a->nd == nd &&
                  a->dimensions[0] == d0 && (nd == 1 || a->dimensions[1] == d1) && (a->flags & kAligned) &&
                  contiguous && (!write || (a->flags & py::detail::npy_api::NPY_ARRAY_WRITEABLE_));
  if (!ok) {
    const py::object arr = py::reinterpret_borrow<py::object>(h);
    throw py::value_error(std::string("compiled control: ") + py::str(what).cast<std::string>() +
                          " must be a float64 array of shape (" + std::to_string(d0) +
                          (nd == 2 ? ", " + std::to_string(d1) : std::string(",")) + ")" +
                          (layout ? std::string(", ") + order + "-contiguous" : std::string()) +
                          (write ? " and writeable" : "") + "; got dtype " +
                          py::str(arr.attr("dtype")).cast<std::string>() + ", shape " +
                          py::str(arr.attr("shape")).cast<std::string>() + (contiguous ? "" : ", not contiguous"));
  }
  return a;
}

inline double* data_of(py::handle h, int nd, py::ssize_t d0, py::ssize_t d1, char order, bool write,
                       PyObject* what) {
  return reinterpret_cast<double*>(array_of(h, nd, d0, d1, order, write, what)->data);
}

// element (i, j) of a 1-D or 2-D float64 array of any strides
inline double at(const py::detail::PyArray_Proxy* a, py::ssize_t i, py::ssize_t j = 0) {
  const char* p = a->data + i * a->strides[0] + (a->nd == 2 ? j * a->strides[1] : 0);
  return *reinterpret_cast<const double*>(p);
}

// obj.<attr> as a fixed-size vector / a 3x3 (copied: the arrays may change under us next cycle)
template <int K>
Eigen::Matrix<double, K, 1> vec(py::handle obj, PyObject* attr) {
  py::object o = get(obj, attr);
  const auto* a = array_of(o, 1, K, 0, 'A', false, attr);
  Eigen::Matrix<double, K, 1> v;
  for (int i = 0; i < K; ++i) v[i] = at(a, i);
  return v;
}
inline VecN vecn(py::handle obj, PyObject* attr, Eigen::Index n) {
  py::object o = get(obj, attr);
  const auto* a = array_of(o, 1, n, 0, 'A', false, attr);
  VecN v(n);
  for (Eigen::Index i = 0; i < n; ++i) v[i] = at(a, i);
  return v;
}
inline Mat3 mat3_of(py::handle o, PyObject* attr) {
  const auto* a = array_of(o, 2, 3, 3, 'A', false, attr);
  Mat3 R;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = at(a, i, j);
  return R;
}
inline Mat3 mat3(py::handle obj, PyObject* attr) { return mat3_of(get(obj, attr), attr); }
// a writeable integrator of the controller state, in place (holds the array while it is used)
struct StateVec {
  py::object array;
  Eigen::Map<Vec> v;
};
inline StateVec state_vec(py::handle state, PyObject* attr, Eigen::Index n) {
  py::object o = get(state, attr);
  double* d = data_of(o, 1, n, 0, 'C', true, attr);
  return StateVec{std::move(o), Eigen::Map<Vec>(d, n)};
}
inline bool seq_is_xyz(py::handle state) {
  py::object s = get(state, N().euler_seq);
  return PyUnicode_Check(s.ptr()) && PyUnicode_CompareWithASCIIString(s.ptr(), "XYZ") == 0;
}
inline void count_step(py::handle state) {  // state.k += 1 (any number, as the Python step)
  py::object k = get(state, N().k);
  static PyObject* const one = PyLong_FromLong(1);
  PyObject* nk = PyNumber_Add(k.ptr(), one);
  if (nk == nullptr) throw py::error_already_set();
  const int rc = PyObject_SetAttr(state.ptr(), N().k, nk);
  Py_DECREF(nk);
  if (rc != 0) throw py::error_already_set();
}

// a new 1-D float64 array holding v (cheaper than pybind11's Eigen return path, which wraps a heap copy)
template <class V>
py::object out(const V& v) {
  py::array_t<double> a(v.size());
  std::copy(v.data(), v.data() + v.size(), a.mutable_data());
  return std::move(a);
}


// The spring tool's length d_e(f) (corrected eq. 2.27), Horner form as robots/tools.py.
struct Spring {
  bool on = false;
  double free_len = 0, clamp_f = 0, clamp_len = 0;
  std::vector<double> c;  // L = free + f (c0 + f (c1 + ... f c5))
  double length(double f) const {
    if (f <= 0.0) return free_len;
    if (f >= clamp_f) return clamp_len;
    double s = c.back();
    for (int k = static_cast<int>(c.size()) - 2; k >= 0; --k) s = c[k] + f * s;
    return free_len + f * s;
  }
};


// ---------------------------------------------------------------------------- Terms (control_terms.cpp)
class Terms {
 public:
  enum Mode { TASK = 0, JOINT = 1, GRAVITY = 2, POSE = 3 };

  // joints: list of (kind, axis (3,), parent, placement (4, 4), mass, lever (3,), inertia (3, 3))
  // frames: list of (name, parent joint, placement (4, 4)); the controlled frame is frames[frame_index];
  // tip_translation: (tip frame index, the Python model's tip translation (3,) array) or None
  Terms(const py::list& joints, const py::list& frames, CRefV armature, const Vec3& gravity, int mode, int frame_index,
        double sing_tol, double dls_damping, py::dict out, py::object tip_translation, py::object spring);
  ~Terms();
  Terms(const Terms&) = delete;
  Terms& operator=(const Terms&) = delete;

  int n() const { return static_cast<int>(n_); }
  Mode mode() const { return mode_; }
  bool spring_on() const { return spring_.on; }

  // one Pinocchio pass at (q, qd); f_e (or nullptr) sets the spring tool's length
  void update(const CRefV& q_in, const CRefV& qd_in, const Vec6* f_e);
  // J^-1 b by LU; damped least squares when the smallest pivot is below sing_tol times the largest.
  // n > 6: J^+ b = M^-1 J^T (J M^-1 J^T)^-1 b (dynamically consistent), the same fallback near singularities
  VecN solve_J(const Vec6& b);
  Vec M_times(const CRefV& y) const { return M.selfadjointView<Eigen::Upper>() * y; }
  RMat4 frame_pose(int k);  // pose of frames[k] at the state of the last update (task mode)

  // outputs (views onto the Python side's arrays)
  Eigen::Map<Eigen::MatrixXd> M{nullptr, 0, 0};
  Eigen::Map<Vec> h{nullptr, 0}, g{nullptr, 0}, q{nullptr, 0}, qd{nullptr, 0};
  Eigen::Map<Eigen::Matrix<double, 6, Eigen::Dynamic>> J{nullptr, 6, 0};
  Eigen::Map<Vec6> Jdqd{nullptr}, V{nullptr};
  Eigen::Map<Vec3> p{nullptr};
  Eigen::Map<Mat3> R{nullptr};
  bool singular = false;

 private:
  double tool_length() const;
  void set_tool_length(double L) const;

  struct Pin;  // the Pinocchio model, data and frame ids (control_terms.cpp)
  std::unique_ptr<Pin> pin_;
  Eigen::Index n_ = 0;
  Mode mode_;
  VecN solve_redundant(const Vec6& b);
  double sing_tol_, lam2_;
  py::dict keep_;
  bool has_tip_ = false;
  Spring spring_;
  py::object robot_;  // the Python Robot whose tool length the tip follows
};

// log3 of a rotation (Pinocchio's, in control_terms.cpp): the rotation-vector orientation error
Vec3 rotation_log(const Mat3& R);

// Comp, the laws and their bindings (control_laws.cpp)
void bind_laws(py::module_& m);
