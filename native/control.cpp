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

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/spatial.hpp>

#include <pybind11/pybind11.h>
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace py = pybind11;
namespace pin = pinocchio;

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

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;

// Python's (a + pi) % (2 pi) - pi: floored modulo, result in [-pi, pi).
inline double wrap(double a) {
  double x = std::fmod(a + kPi, kTwoPi);
  if (x != 0.0 && x < 0.0) x += kTwoPi;
  return x - kPi;
}

// ---- fast reads of the hot loop's NumPy arrays (no conversion, no new objects): a controller step
// reads ~12 small arrays, and pybind11's Eigen::Ref caster costs ~0.25 us each.
PyObject* name(const char* s) { return PyUnicode_InternFromString(s); }

struct Names {
  PyObject *q, *qd, *f_e, *p, *R, *v, *a, *f_d, *S, *R_WC, *qdd, *i_q, *i_x, *i_f, *euler_seq, *k;
  Names()
      : q(name("q")), qd(name("qd")), f_e(name("f_e")), p(name("p")), R(name("R")), v(name("v")), a(name("a")),
        f_d(name("f_d")), S(name("S")), R_WC(name("R_WC")), qdd(name("qdd")), i_q(name("i_q")), i_x(name("i_x")),
        i_f(name("i_f")), euler_seq(name("euler_seq")), k(name("k")) {}
};
const Names& N() {
  static const Names n;
  return n;
}

// obj.<attr>, a new reference (error if absent)
py::object get(py::handle obj, PyObject* attr) {
  PyObject* o = PyObject_GetAttr(obj.ptr(), attr);
  if (o == nullptr) throw py::error_already_set();
  return py::reinterpret_steal<py::object>(o);
}

// The float64 array behind h, checked: nd dimensions (d0,) or (d0, d1); `order` 'C' or 'F' contiguous, or 'A'
// for any strides (read element by element with at()).
const py::detail::PyArray_Proxy* array_of(py::handle h, int nd, py::ssize_t d0, py::ssize_t d1, char order,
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

double* data_of(py::handle h, int nd, py::ssize_t d0, py::ssize_t d1, char order, bool write, PyObject* what) {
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
VecN vecn(py::handle obj, PyObject* attr, Eigen::Index n) {
  py::object o = get(obj, attr);
  const auto* a = array_of(o, 1, n, 0, 'A', false, attr);
  VecN v(n);
  for (Eigen::Index i = 0; i < n; ++i) v[i] = at(a, i);
  return v;
}
Mat3 mat3_of(py::handle o, PyObject* attr) {
  const auto* a = array_of(o, 2, 3, 3, 'A', false, attr);
  Mat3 R;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = at(a, i, j);
  return R;
}
Mat3 mat3(py::handle obj, PyObject* attr) { return mat3_of(get(obj, attr), attr); }
// a writeable integrator of the controller state, in place (holds the array while it is used)
struct StateVec {
  py::object array;
  Eigen::Map<Vec> v;
};
StateVec state_vec(py::handle state, PyObject* attr, Eigen::Index n) {
  py::object o = get(state, attr);
  double* d = data_of(o, 1, n, 0, 'C', true, attr);
  return StateVec{std::move(o), Eigen::Map<Vec>(d, n)};
}
bool seq_is_xyz(py::handle state) {
  py::object s = get(state, N().euler_seq);
  return PyUnicode_Check(s.ptr()) && PyUnicode_CompareWithASCIIString(s.ptr(), "XYZ") == 0;
}
void count_step(py::handle state) {  // state.k += 1 (any number, as the Python step)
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

pin::SE3 se3(const RMat4& X) { return pin::SE3(Mat3(X.block<3, 3>(0, 0)), Vec3(X.block<3, 1>(0, 3))); }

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

}  // namespace

// ---------------------------------------------------------------------------- Terms
class Terms {
 public:
  enum Mode { TASK = 0, JOINT = 1, GRAVITY = 2, POSE = 3 };

  // joints: list of (kind, axis (3,), parent, placement (4, 4), mass, lever (3,), inertia (3, 3))
  // frames: list of (name, parent joint, placement (4, 4)); the controlled frame is frames[frame_index];
  // tip_translation: (tip frame index, the Python model's tip translation (3,) array) or None
  Terms(const py::list& joints, const py::list& frames, CRefV armature, const Vec3& gravity, int mode, int frame_index,
        double sing_tol, double dls_damping, py::dict out, py::object tip_translation, py::object spring)
      : mode_(static_cast<Mode>(mode)), sing_tol_(sing_tol), lam2_(dls_damping * dls_damping) {
    for (auto item : joints) {
      auto t = item.cast<py::tuple>();
      auto kind = t[0].cast<std::string>();
      Vec3 axis = t[1].cast<Vec3>();
      auto parent = t[2].cast<int>();
      RMat4 X = t[3].cast<RMat4>();
      double mass = t[4].cast<double>();
      Vec3 lever = t[5].cast<Vec3>();
      Mat3 I = t[6].cast<RMat3>();
      pin::JointIndex jid;
      const std::string name = "j" + std::to_string(model_.njoints);
      if (kind.find("Unaligned") != std::string::npos && !(axis.norm() > 0.0))
        throw std::invalid_argument("compiled terms: joint " + std::to_string(model_.njoints) + " (" + kind +
                                    ") has a zero axis");
      if (kind == "JointModelRX") jid = model_.addJoint(parent, pin::JointModelRX(), se3(X), name);
      else if (kind == "JointModelRY") jid = model_.addJoint(parent, pin::JointModelRY(), se3(X), name);
      else if (kind == "JointModelRZ") jid = model_.addJoint(parent, pin::JointModelRZ(), se3(X), name);
      else if (kind == "JointModelRevoluteUnaligned")
        jid = model_.addJoint(parent, pin::JointModelRevoluteUnaligned(axis), se3(X), name);
      else if (kind == "JointModelPX") jid = model_.addJoint(parent, pin::JointModelPX(), se3(X), name);
      else if (kind == "JointModelPY") jid = model_.addJoint(parent, pin::JointModelPY(), se3(X), name);
      else if (kind == "JointModelPZ") jid = model_.addJoint(parent, pin::JointModelPZ(), se3(X), name);
      else if (kind == "JointModelPrismaticUnaligned")
        jid = model_.addJoint(parent, pin::JointModelPrismaticUnaligned(axis), se3(X), name);
      else throw std::invalid_argument("compiled terms: joint type " + kind + " is not supported");
      model_.appendBodyToJoint(jid, pin::Inertia(mass, lever, I), pin::SE3::Identity());
    }
    n_ = model_.nv;
    if (n_ > kMaxJoints)
      throw std::invalid_argument("compiled terms: " + std::to_string(n_) + " joints; the compiled cycle holds at most " +
                                  std::to_string(kMaxJoints) + " (use backend='python')");
    if (armature.size() != n_) throw std::invalid_argument("armature must have one value per joint");
    model_.armature = armature;
    model_.gravity.linear(gravity);
    for (auto item : frames) {
      auto t = item.cast<py::tuple>();
      model_.addFrame(pin::Frame(t[0].cast<std::string>(), t[1].cast<int>(), se3(t[2].cast<RMat4>()), pin::OP_FRAME));
    }
    if (frame_index < 0 || frame_index >= static_cast<int>(py::len(frames)))
      throw std::invalid_argument("frame_index out of range");
    fid_ = static_cast<pin::FrameIndex>(model_.nframes - py::len(frames) + frame_index);
    data_ = pin::Data(model_);
    fid_first_ = static_cast<pin::FrameIndex>(model_.nframes - py::len(frames));

    // the output buffers (NumPy arrays owned by the Python side)
    keep_ = out;
    auto buf = [&](const char* k, int nd, py::ssize_t d0, py::ssize_t d1, char order) {
      py::object key = py::str(k);
      return data_of(out[key], nd, d0, d1, order, true, key.ptr());
    };
    new (&M) Eigen::Map<Eigen::MatrixXd>(buf("M", 2, n_, n_, 'F'), n_, n_);
    new (&h) Eigen::Map<Vec>(buf("h", 1, n_, 0, 'C'), n_);
    new (&g) Eigen::Map<Vec>(buf("g", 1, n_, 0, 'C'), n_);
    new (&q) Eigen::Map<Vec>(buf("q", 1, n_, 0, 'C'), n_);
    new (&qd) Eigen::Map<Vec>(buf("qd", 1, n_, 0, 'C'), n_);
    new (&J) Eigen::Map<Eigen::Matrix<double, 6, Eigen::Dynamic>>(buf("J", 2, 6, n_, 'F'), 6, n_);
    new (&Jdqd) Eigen::Map<Vec6>(buf("Jdqd", 1, 6, 0, 'C'));
    new (&V) Eigen::Map<Vec6>(buf("V", 1, 6, 0, 'C'));
    new (&p) Eigen::Map<Vec3>(buf("p", 1, 3, 0, 'C'));
    new (&R) Eigen::Map<Mat3>(buf("R", 2, 3, 3, 'F'));
    J.setZero();

    // the robot's tool length (Robot.tool_length): read every cycle into the tip frame; the spring sets it
    // through Robot.set_tool_length, which validates it and moves the Python model's tip too
    if (!tip_translation.is_none()) {
      auto t = tip_translation.cast<py::tuple>();
      const int k = t[0].cast<int>();
      if (k < 0 || k >= static_cast<int>(py::len(frames))) throw std::invalid_argument("tip frame index out of range");
      tip_fid_ = static_cast<pin::FrameIndex>(fid_first_ + k);
      robot_ = t[1];
      has_tip_ = true;
    }
    if (!spring.is_none()) {
      auto s = spring.cast<py::tuple>();
      spring_.on = true;
      spring_.free_len = s[0].cast<double>();
      spring_.c = s[1].cast<std::vector<double>>();
      spring_.clamp_f = s[2].cast<double>();
      spring_.clamp_len = s[3].cast<double>();
      if (spring_.c.empty() || !has_tip_) throw std::invalid_argument("spring tool needs coefficients and the tip");
    }
  }

  int n() const { return static_cast<int>(n_); }
  Mode mode() const { return mode_; }
  bool spring_on() const { return spring_.on; }

  double tool_length() const {
    static PyObject* const attr = PyUnicode_InternFromString("_tool_length");
    py::object v = get(robot_, attr);
    const double L = PyFloat_AsDouble(v.ptr());
    if (L == -1.0 && PyErr_Occurred()) throw py::error_already_set();
    return L;
  }

  void set_tool_length(double L) const {
    static PyObject* const name = PyUnicode_InternFromString("set_tool_length");
    py::object v = py::float_(L);
    PyObject* r = PyObject_CallMethodObjArgs(robot_.ptr(), name, v.ptr(), nullptr);
    if (r == nullptr) throw py::error_already_set();
    Py_DECREF(r);
  }

  template <class VQ, class VD>
  void update(const VQ& q_in, const VD& qd_in, const Vec6* f_e) {
    if (q_in.size() != n_ || qd_in.size() != n_)
      throw std::invalid_argument("compiled terms: q and qd need " + std::to_string(n_) + " entries, got " +
                                  std::to_string(q_in.size()) + " and " + std::to_string(qd_in.size()));
    q = q_in;
    qd = qd_in;
    if (mode_ == GRAVITY) {
      g = pin::computeGeneralizedGravity(model_, data_, q);
      return;
    }
    if (mode_ == JOINT) {
      M = pin::crba(model_, data_, q);
      h = pin::nonLinearEffects(model_, data_, q, qd);
      g = pin::computeGeneralizedGravity(model_, data_, q);
      return;
    }
    if (mode_ == POSE) {  // kinematics, joint Jacobians and gravity only (task PID + gravity)
      pin::computeJointJacobians(model_, data_, q);
      g = pin::computeGeneralizedGravity(model_, data_, q);
    } else {
      pin::computeAllTerms(model_, data_, q, qd);
    }
    if (spring_.on && f_e != nullptr) {
      const auto z = data_.oMi[n_].rotation().col(2);  // flange z axis in W
      const Vec6& f = *f_e;
      const double f_ax = z[0] * f[0] + z[1] * f[1] + z[2] * f[2];
      const double L = spring_.length(f_ax);
      if (L != tool_length()) set_tool_length(L);  // as ModelTerms does (a NaN force raises there)
    }
    if (has_tip_) model_.frames[tip_fid_].placement.translation()[2] = tool_length();
    const pin::SE3& oMf = pin::updateFramePlacement(model_, data_, fid_);
    p = oMf.translation();
    R = oMf.rotation();
    pin::getFrameJacobian(model_, data_, fid_, pin::LOCAL_WORLD_ALIGNED, J);
    V.noalias() = J * qd;
    if (mode_ == POSE) return;  // M, h and J_dot qd stay zero
    Jdqd = pin::getFrameClassicalAcceleration(model_, data_, fid_, pin::LOCAL_WORLD_ALIGNED).toVector();
    M = data_.M;
    h = data_.nle;
    g = data_.g;
  }

  // J^-1 b by LU; damped least squares when the smallest pivot is below sing_tol times the largest
  Vec6 solve_J(const Vec6& b) {
    const Mat6 Jm = J;
    Eigen::PartialPivLU<Mat6> lu(Jm);
    const Vec6 d = lu.matrixLU().diagonal().cwiseAbs();
    if (d.minCoeff() > sing_tol_ * d.maxCoeff()) {
      singular = false;
      return lu.solve(b);
    }
    singular = true;
    Mat6 A = Jm * Jm.transpose();
    A.diagonal().array() += lam2_;
    return Jm.transpose() * A.llt().solve(b);
  }

  Vec M_times(const CRefV& y) const { return M.selfadjointView<Eigen::Upper>() * y; }

  RMat4 frame_pose(int k) {  // pose of frames[k] at the state of the last update (task mode)
    const auto fid = static_cast<pin::FrameIndex>(fid_first_ + k);
    if (k < 0 || fid >= static_cast<pin::FrameIndex>(model_.nframes)) throw std::out_of_range("frame index");
    if (has_tip_) model_.frames[tip_fid_].placement.translation()[2] = tool_length();
    RMat4 X = pin::updateFramePlacement(model_, data_, fid).toHomogeneousMatrix();
    return X;
  }

  // outputs (views onto the Python side's arrays)
  Eigen::Map<Eigen::MatrixXd> M{nullptr, 0, 0};
  Eigen::Map<Vec> h{nullptr, 0}, g{nullptr, 0}, q{nullptr, 0}, qd{nullptr, 0};
  Eigen::Map<Eigen::Matrix<double, 6, Eigen::Dynamic>> J{nullptr, 6, 0};
  Eigen::Map<Vec6> Jdqd{nullptr}, V{nullptr};
  Eigen::Map<Vec3> p{nullptr};
  Eigen::Map<Mat3> R{nullptr};
  bool singular = false;

 private:
  pin::Model model_;
  pin::Data data_;
  pin::FrameIndex fid_ = 0, fid_first_ = 0, tip_fid_ = 0;
  Eigen::Index n_ = 0;
  Mode mode_;
  double sing_tol_, lam2_;
  py::dict keep_;
  bool has_tip_ = false;
  Spring spring_;
  py::object robot_;  // the Python Robot whose tool length the tip follows
};

// ---------------------------------------------------------------------------- Comp (h_hat)
class Comp {
 public:
  Comp(bool gravity, bool coriolis, bool contact, py::object friction, py::object balancer, int n)
      : gravity_(gravity), coriolis_(coriolis), contact_(contact), n_(n) {
    if (n < 1 || n > kMaxJoints) throw std::invalid_argument("compiled h_hat: n must be 1.." + std::to_string(kMaxJoints));
    if (!friction.is_none()) {  // (Fc, dF, inv_vs, delta, Fv, c56, inv_smooth)
      auto t = friction.cast<py::tuple>();
      fr_ = true;
      Fc_ = t[0].cast<Vec>();
      dF_ = t[1].cast<Vec>();
      inv_vs_ = t[2].cast<Vec>();
      delta_ = t[3].cast<Vec>();
      Fv_ = t[4].cast<Vec>();
      c56_ = t[5].cast<double>();
      inv_smooth_ = t[6].cast<double>();
      for (const Vec* v : {&Fc_, &dF_, &inv_vs_, &delta_, &Fv_})
        if (v->size() != n) throw std::invalid_argument("friction parameters need one value per joint");
      if (c56_ != 0.0 && n < 6) throw std::invalid_argument("wrist coupling needs 6 joints");
    }
    if (!balancer.is_none()) {  // (joint, a, b, theta0, k, F0, L0)
      auto t = balancer.cast<py::tuple>();
      bal_ = true;
      bj_ = t[0].cast<int>();
      a_ = t[1].cast<double>(); b_ = t[2].cast<double>(); th0_ = t[3].cast<double>();
      k_ = t[4].cast<double>(); F0_ = t[5].cast<double>(); L0_ = t[6].cast<double>();
      if (bj_ < 0 || bj_ >= n) throw std::invalid_argument("balancer joint out of range");
    }
  }

  bool needs_jacobian() const { return contact_; }

  VecN torque(const Terms& T, const Vec6& f_e) const {
    if (T.n() != n_)
      throw std::invalid_argument("compiled h_hat: built for " + std::to_string(n_) + " joints, terms have " +
                                  std::to_string(T.n()));
    VecN out(n_);
    if (gravity_ && coriolis_) out = T.h;
    else if (gravity_) out = T.g;
    else if (coriolis_) out = T.h - T.g;
    else out.setZero();
    if (contact_) out.noalias() += T.J.transpose() * f_e;
    if (fr_) {
      VecN w = T.qd;
      if (c56_ != 0.0) w[5] += c56_ * w[4];
      VecN phi(n_);
      for (Eigen::Index i = 0; i < n_; ++i) {
        const double x = std::abs(w[i] * inv_vs_[i]);
        phi[i] = std::tanh(w[i] * inv_smooth_) * (Fc_[i] + dF_[i] * std::exp(-std::pow(x, delta_[i]))) + Fv_[i] * w[i];
      }
      if (c56_ != 0.0) phi[4] += c56_ * phi[5];
      out += phi;
    }
    if (bal_) {
      const double th = T.q[bj_] + th0_;
      const double L = std::sqrt(a_ * a_ + b_ * b_ - 2.0 * a_ * b_ * std::cos(th));
      const double F = F0_ + k_ * (L - L0_);
      out[bj_] += F * (a_ * b_ * std::sin(th) / L);
    }
    return out;
  }

 private:
  bool gravity_, coriolis_, contact_;
  Eigen::Index n_;
  bool fr_ = false, bal_ = false;
  Vec Fc_, dF_, inv_vs_, delta_, Fv_;
  double c56_ = 0, inv_smooth_ = 0;
  int bj_ = 0;
  double a_ = 0, b_ = 0, th0_ = 0, k_ = 0, F0_ = 0, L0_ = 0;
};

// ---------------------------------------------------------------------------- task-space pieces
namespace {

// XYZ Euler angles (eq. 2.7)
inline Vec3 xyz_angles(const Mat3& r) {
  return Vec3(std::atan2(-r(1, 2), r(2, 2)), std::atan2(r(0, 2), std::hypot(r(0, 0), r(0, 1))),
              std::atan2(-r(0, 1), r(0, 0)));
}

// Pose error e = (p_d - p, e_o) of frames.PoseError; false if the XYZ set is too close to gimbal lock.
// rotvec: e_o = log3(R_d R^T). euler: e_o = E_R(phi) wrap(phi_d - phi), XYZ set.
bool pose_error(const Vec3& p_d, const Mat3& R_d, const Terms& T, bool rotvec, double switch_below, Vec6& e) {
  e.head<3>() = p_d - T.p;
  if (rotvec) {
    const Mat3 Rerr = R_d * T.R.transpose();
    e.tail<3>() = pin::log3(Rerr);
    return true;
  }
  const Mat3 R = T.R;
  if (std::hypot(R(0, 0), R(0, 1)) < switch_below) return false;
  const Vec3 ang = xyz_angles(R), angd = xyz_angles(R_d);
  const double a = ang[0], b = ang[1];
  const double da = wrap(angd[0] - a), db = wrap(angd[1] - b), dc = wrap(angd[2] - ang[2]);
  const double ca = std::cos(a), sa = std::sin(a), cb = std::cos(b), sb = std::sin(b);
  e[3] = da + sb * dc;
  e[4] = ca * db - sa * cb * dc;
  e[5] = sa * db + ca * cb * dc;
  return true;
}

// The compliance frame: v in W -> C and back (R_WC block-diagonal); identity when absent.
struct CFrame {
  bool on = false;
  Mat3 R;
  explicit CFrame(const py::object& R_WC) {
    if (!R_WC.is_none()) {
      on = true;
      R = mat3_of(R_WC, N().R_WC);
    }
  }
  Vec6 toC(const Vec6& v) const {
    if (!on) return v;
    Vec6 o;
    o.head<3>().noalias() = R.transpose() * v.head<3>();
    o.tail<3>().noalias() = R.transpose() * v.tail<3>();
    return o;
  }
  Vec6 toW(const Vec6& v) const {
    if (!on) return v;
    Vec6 o;
    o.head<3>().noalias() = R * v.head<3>();
    o.tail<3>().noalias() = R * v.tail<3>();
    return o;
  }
};

template <class E, class L>
inline void integrate(RefV i, double dt, const E& err, const L& limit, bool clamped) {
  i += dt * err;
  if (clamped) i = i.cwiseMax(-limit).cwiseMin(limit);
}

struct ForceG {
  Vec6 kfp, kfi, kfd, lim;
  bool clamped;
};

ForceG force_gains(const py::object& g) {
  return ForceG{g.attr("kfp").cast<Vec6>(), g.attr("kfi").cast<Vec6>(), g.attr("kfd").cast<Vec6>(),
                g.attr("fi_limit").cast<Vec6>(), g.attr("clamped").cast<bool>()};
}

struct ImpG {
  Mat6 Linv;
  Vec6 Linv_d, B, K;
  bool diagonal;
  Vec6 times(const Vec6& v) const { return diagonal ? Vec6(Linv_d.cwiseProduct(v)) : Vec6(Linv * v); }
};

ImpG impedance_gains(const py::object& g) {
  ImpG o;
  o.diagonal = g.attr("diagonal").cast<bool>();
  if (o.diagonal) o.Linv_d = g.attr("Lambda_inv").cast<Vec6>();
  else o.Linv = g.attr("Lambda_inv").cast<RMat6>();
  o.B = g.attr("B").cast<Vec6>();
  o.K = g.attr("K").cast<Vec6>();
  return o;
}

struct PIDG {
  Vec kp, kd, ki, lim;
  bool clamped, has_i;
};

PIDG pid_gains(const py::object& g) {
  PIDG o{g.attr("kp").cast<Vec>(), g.attr("kd").cast<Vec>(), g.attr("ki").cast<Vec>(), g.attr("i_limit").cast<Vec>(),
         g.attr("clamped").cast<bool>(), false};
  o.has_i = (o.ki.array() > 0).any();
  return o;
}

// The task-space options every task-space kernel shares.
struct TaskOpts {
  bool rotvec;
  double switch_below, dt;
};

TaskOpts task_opts(bool rotvec, double switch_below, double dt) { return TaskOpts{rotvec, switch_below, dt}; }

// tau = M J^-1 (w - J_dot qd) + h  (eqs. 3.5, 3.11, 3.16)
inline VecN tau_from_accel(Terms& T, const Vec6& w, const VecN& h) {
  const Vec6 y = T.solve_J(w - T.Jdqd);
  VecN tau = h;
  tau.noalias() += T.M.selfadjointView<Eigen::Upper>() * VecN(y);
  return tau;
}

}  // namespace

// ---------------------------------------------------------------------------- one cycle's inputs
// Read from the Python objects of control.base: Measurement m (q, qd, f_e), Reference r, ControllerState.
struct TaskIn {
  Vec3 p;
  Mat3 R;
  Vec6 v, a, f_d, S, f_e;
  CFrame C;
  TaskIn(py::handle m, py::handle r, bool need_fd, bool need_S)
      : p(vec<3>(r, N().p)), R(mat3(r, N().R)), v(vec<6>(r, N().v)), a(vec<6>(r, N().a)),
        f_d(need_fd ? vec<6>(r, N().f_d) : Vec6::Zero()), S(need_S ? vec<6>(r, N().S) : Vec6::Ones()),
        f_e(vec<6>(m, N().f_e)), C(get(r, N().R_WC)) {}
};

// Update T from m if asked (the controller's own terms), then check the orientation error can run here.
bool prepare(Terms& T, py::handle m, py::handle state, bool update, const TaskOpts& o, bool pose) {
  if (update) {
    const Eigen::Index n = T.n();
    const VecN q = vecn(m, N().q, n), qd = vecn(m, N().qd, n);
    const Vec6 f = vec<6>(m, N().f_e);
    T.update(q, qd, &f);
  }
  return !pose || o.rotvec || seq_is_xyz(state);
}

// The terms and h_hat a controller owns, held by its kernel so the common call is run_own(m, r, state).
struct Own {
  py::object t, c;  // keep the Python objects alive
  Terms* T = nullptr;
  const Comp* C = nullptr;
  void own(py::object terms, py::object comp) {
    t = terms;
    c = comp;
    T = terms.is_none() ? nullptr : terms.cast<Terms*>();
    C = comp.is_none() ? nullptr : comp.cast<const Comp*>();
  }
};

// The common opening of a task-space step: update, the orientation check, e = pose error, ed = v_d - J qd.
// nullopt: the Python step must take this cycle.
struct TaskStart {
  TaskIn in;
  Vec6 e, ed;
};

std::optional<TaskStart> start(Terms& T, py::handle m, py::handle r, py::handle st, bool update, const TaskOpts& o,
                               bool need_fd, bool need_S) {
  if (T.n() != 6) throw std::invalid_argument("compiled task-space law: terms of " + std::to_string(T.n()) +
                                              " joints; J must be 6 x 6");
  if (!prepare(T, m, st, update, o, true)) return std::nullopt;
  std::optional<TaskStart> s(std::in_place, TaskStart{TaskIn(m, r, need_fd, need_S), Vec6(), Vec6()});
  if (!pose_error(s->in.p, s->in.R, T, o.rotvec, o.switch_below, s->e)) return std::nullopt;
  s->ed = s->in.v - T.V;
  return s;
}

// ---------------------------------------------------------------------------- the control laws
// Each run() returns the torque (n,), or None when the Python step must take this cycle (the terms
// are updated either way). The Python twin of each law is named beside it.
class Parallel : public Own {  // eqs. 3.12-3.16, control/parallel.py
 public:
  Parallel(py::object gains, bool rotvec, double switch_below, double dt)
      : gi_(impedance_gains(gains.attr("impedance"))), gf_(force_gains(gains.attr("force"))),
        o_(task_opts(rotvec, switch_below, dt)) {}
  py::object run(Terms& T, const Comp& comp, py::handle m, py::handle r, py::handle st, bool update) const {
    const auto s = start(T, m, r, st, update, o_, true, false);
    if (!s) return py::none();
    const TaskIn& in = s->in;
    const Vec6 &e = s->e, &ed = s->ed;
    const CFrame& C = in.C;
    auto i_f_held = state_vec(st, N().i_f, 6);
    auto& i_f = i_f_held.v;
    const Vec6 w_x = gi_.times(gi_.B.cwiseProduct(C.toC(ed)) + gi_.K.cwiseProduct(C.toC(e)));  // eq. 3.13
    const Vec6 fd = C.toC(in.f_d);
    const Vec6 ef = fd - C.toC(in.f_e);
    integrate(i_f, o_.dt, ef, gf_.lim, gf_.clamped);
    const Vec6 w_f = gi_.times(fd + gf_.kfp.cwiseProduct(ef) + gf_.kfi.cwiseProduct(Vec6(i_f)) -
                               gf_.kfd.cwiseProduct(C.toC(T.V)));  // eq. 3.14, -K_fD xd
    const Vec6 w = in.a + C.toW(w_x + w_f);                       // eq. 3.15
    count_step(st);
    return out(tau_from_accel(T, w, comp.torque(T, in.f_e)));  // eq. 3.16
  }

 private:
  ImpG gi_;
  ForceG gf_;
  TaskOpts o_;
};

class Impedance : public Own {  // eq. 3.11, control/impedance.py
 public:
  Impedance(py::object gains, bool rotvec, double switch_below, double dt)
      : g_(impedance_gains(gains)), o_(task_opts(rotvec, switch_below, dt)) {}
  py::object run(Terms& T, const Comp& comp, py::handle m, py::handle r, py::handle st, bool update) const {
    const auto s = start(T, m, r, st, update, o_, false, false);
    if (!s) return py::none();
    const TaskIn& in = s->in;
    const Vec6 &e = s->e, &ed = s->ed;
    const CFrame& C = in.C;
    const Vec6 fC = g_.B.cwiseProduct(C.toC(ed)) + g_.K.cwiseProduct(C.toC(e)) - C.toC(in.f_e);
    const Vec6 w = in.a + C.toW(g_.times(fC));
    count_step(st);
    return out(tau_from_accel(T, w, comp.torque(T, in.f_e)));
  }

 private:
  ImpG g_;
  TaskOpts o_;
};

class Hybrid : public Own {  // eqs. 3.4-3.6, control/hybrid.py
 public:
  Hybrid(py::object gains, bool jdot_selected, bool rotvec, double switch_below, double dt)
      : kp_(gains.attr("motion").attr("kp").cast<Vec6>()), kd_(gains.attr("motion").attr("kd").cast<Vec6>()),
        gf_(force_gains(gains.attr("force"))), jdot_selected_(jdot_selected),
        o_(task_opts(rotvec, switch_below, dt)) {}
  py::object run(Terms& T, const Comp& comp, py::handle m, py::handle r, py::handle st, bool update) const {
    const auto s = start(T, m, r, st, update, o_, true, true);
    if (!s) return py::none();
    const TaskIn& in = s->in;
    const Vec6 &e = s->e, &ed = s->ed;
    const CFrame& C = in.C;
    const Vec6& S = in.S;
    const Vec6 nS = Vec6::Ones() - S;
    auto i_f_held = state_vec(st, N().i_f, 6);
    auto& i_f = i_f_held.v;
    const Vec6 uC = C.toC(in.a) + kp_.cwiseProduct(C.toC(e)) + kd_.cwiseProduct(C.toC(ed));  // eq. 3.5
    Vec6 y;
    if (jdot_selected_) y = T.solve_J(C.toW(S.cwiseProduct(uC - C.toC(T.Jdqd))));
    else y = T.solve_J(C.toW(S.cwiseProduct(uC)) - T.Jdqd);
    const Vec6 fd = C.toC(in.f_d);
    const Vec6 ef = fd - C.toC(in.f_e);
    integrate(i_f, o_.dt, nS.cwiseProduct(ef), gf_.lim, gf_.clamped);  // eq. 3.6
    const Vec6 F = nS.cwiseProduct(fd + gf_.kfp.cwiseProduct(ef) + gf_.kfi.cwiseProduct(Vec6(i_f)) -
                                   gf_.kfd.cwiseProduct(C.toC(T.V)));
    VecN h = comp.torque(T, in.f_e);
    h.noalias() += T.J.transpose() * C.toW(F);
    h.noalias() += T.M.selfadjointView<Eigen::Upper>() * VecN(y);
    count_step(st);
    return out(h);
  }

 private:
  Vec6 kp_, kd_;
  ForceG gf_;
  bool jdot_selected_;
  TaskOpts o_;
};

class Force : public Own {  // eq. 3.3, control/force.py
 public:
  Force(py::object gains, double dt) : g_(force_gains(gains)), o_(task_opts(false, 0.0, dt)) {}
  py::object run(Terms& T, const Comp& comp, py::handle m, py::handle r, py::handle st, bool update) const {
    prepare(T, m, st, update, o_, false);
    const Vec6 f_d = vec<6>(r, N().f_d), f_e = vec<6>(m, N().f_e);
    const CFrame C(get(r, N().R_WC));
    auto i_f_held = state_vec(st, N().i_f, 6);
    auto& i_f = i_f_held.v;
    const Vec6 fd = C.toC(f_d);
    const Vec6 ef = fd - C.toC(f_e);
    integrate(i_f, o_.dt, ef, g_.lim, g_.clamped);
    const Vec6 F = fd + g_.kfp.cwiseProduct(ef) + g_.kfi.cwiseProduct(Vec6(i_f)) - g_.kfd.cwiseProduct(C.toC(T.V));
    VecN tau = comp.torque(T, f_e);
    tau.noalias() += T.J.transpose() * C.toW(F);
    count_step(st);
    return out(tau);
  }

 private:
  ForceG g_;
  TaskOpts o_;
};

// task PID (eq. 3.2 through J^T, control/task_pid.py) and task computed torque (control/computed_torque.py)
class TaskPD : public Own {
 public:
  TaskPD(py::object gains, bool computed_torque, bool rotvec, double switch_below, double dt)
      : g_(pid_gains(gains)), ct_(computed_torque), o_(task_opts(rotvec, switch_below, dt)) {}
  py::object run(Terms& T, const Comp& comp, py::handle m, py::handle r, py::handle st, bool update) const {
    const auto s = start(T, m, r, st, update, o_, false, false);
    if (!s) return py::none();
    const TaskIn& in = s->in;
    const Vec6 &e = s->e, &ed = s->ed;
    const CFrame& C = in.C;
    auto i_x_held = state_vec(st, N().i_x, 6);
    auto& i_x = i_x_held.v;
    if (!ct_) {  // tau = J^T [K_P e + K_D ed + K_I int e] + h_hat
      const Vec6 eC = C.toC(e), edC = C.toC(ed);
      integrate(i_x, o_.dt, eC, g_.lim, g_.clamped);
      const Vec6 F = C.toW(g_.kp.cwiseProduct(eC) + g_.kd.cwiseProduct(edC) + g_.ki.cwiseProduct(Vec(i_x)));
      VecN tau = comp.torque(T, in.f_e);
      tau.noalias() += T.J.transpose() * F;
      count_step(st);
      return out(tau);
    }
    Vec6 u;
    if (!C.on) {
      u = in.a + g_.kd.cwiseProduct(ed) + g_.kp.cwiseProduct(e);
      if (g_.has_i) {
        integrate(i_x, o_.dt, e, g_.lim, g_.clamped);
        u += g_.ki.cwiseProduct(Vec(i_x));
      }
    } else {
      const Vec6 eC = C.toC(e);
      Vec6 uC = g_.kd.cwiseProduct(C.toC(ed)) + g_.kp.cwiseProduct(eC);
      if (g_.has_i) {
        integrate(i_x, o_.dt, eC, g_.lim, g_.clamped);
        uC += g_.ki.cwiseProduct(Vec(i_x));
      }
      u = in.a + C.toW(uC);
    }
    count_step(st);
    return out(tau_from_accel(T, u, comp.torque(T, in.f_e)));
  }

 private:
  PIDG g_;
  bool ct_;
  TaskOpts o_;
};

// joint PID (eq. 3.1, control/joint_pid.py) and joint computed torque (Fig. 3.4, control/computed_torque.py)
class JointPD : public Own {
 public:
  JointPD(py::object gains, bool computed_torque, double dt) : g_(pid_gains(gains)), ct_(computed_torque), dt_(dt) {
    if (g_.kp.size() > kMaxJoints)
      throw std::invalid_argument("compiled joint law: at most " + std::to_string(kMaxJoints) + " joints");
  }
  // T and comp None: the bare eq. 3.1
  py::object run(Terms* T, const Comp* comp, py::handle m, py::handle r, py::handle st, bool update) const {
    const Eigen::Index n = g_.kp.size();
    if (T != nullptr && T->n() != n)
      throw std::invalid_argument("compiled joint law: gains for " + std::to_string(n) + " joints, terms have " +
                                  std::to_string(T->n()));
    if (T != nullptr && comp == nullptr) throw std::logic_error("compiled joint law: terms without h_hat");
    const VecN q = vecn(m, N().q, n), qd = vecn(m, N().qd, n);
    const Vec6 f_e = vec<6>(m, N().f_e);
    if (T != nullptr && update) T->update(q, qd, &f_e);
    const VecN q_d = vecn(r, N().q, n), qd_d = vecn(r, N().qd, n);
    const VecN qdd_d = ct_ ? vecn(r, N().qdd, n) : VecN::Zero(n);  // every input read before the state moves
    auto i_q_held = state_vec(st, N().i_q, n);
    auto& i_q = i_q_held.v;
    const VecN e = q_d - q;
    integrate(i_q, dt_, e, g_.lim, g_.clamped);
    VecN tau;
    if (ct_) {  // M [qdd_d + K_D (qd_d - qd) + K_P e + K_I int e] + h_hat
      const VecN u = qdd_d + g_.kd.cwiseProduct(qd_d - qd) + g_.kp.cwiseProduct(e) + g_.ki.cwiseProduct(VecN(i_q));
      tau = comp->torque(*T, f_e);
      tau.noalias() += T->M.selfadjointView<Eigen::Upper>() * u;
    } else {
      tau = g_.kp.cwiseProduct(e) + g_.kd.cwiseProduct(qd_d - qd) + g_.ki.cwiseProduct(VecN(i_q));
      if (T != nullptr) tau += comp->torque(*T, f_e);
    }
    count_step(st);
    return out(tau);
  }

 private:
  PIDG g_;
  bool ct_;
  double dt_;
};

// ---------------------------------------------------------------------------- bindings
template <class Law>
void bind_law(py::class_<Law>& c) {
  c.def("run", &Law::run)
      .def("own", &Law::own)
      .def("run_own", [](const Law& k, py::handle m, py::handle r, py::handle st) {
        if (k.T == nullptr || k.C == nullptr) throw std::logic_error("run_own before own(terms, comp)");
        return k.run(*k.T, *k.C, m, r, st, true);
      });
}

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
      .def("solve_J", [](Terms& T, const V6& b) { return Vec6(T.solve_J(b)); })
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

  py::class_<Comp>(m, "Comp")
      .def(py::init<bool, bool, bool, py::object, py::object, int>())
      .def("torque", [](const Comp& c, const Terms& T, const V6& f_e) { return c.torque(T, f_e); });

  // run(terms, comp, measurement, reference, state, update) -> tau (n,) or None;
  // own(terms, comp) then run_own(measurement, reference, state): the controller's own terms, updated from m
  bind_law(py::class_<Parallel>(m, "Parallel").def(py::init<py::object, bool, double, double>()));
  bind_law(py::class_<Impedance>(m, "Impedance").def(py::init<py::object, bool, double, double>()));
  bind_law(py::class_<Hybrid>(m, "Hybrid").def(py::init<py::object, bool, bool, double, double>()));
  bind_law(py::class_<Force>(m, "Force").def(py::init<py::object, double>()));
  bind_law(py::class_<TaskPD>(m, "TaskPD").def(py::init<py::object, bool, bool, double, double>()));
  py::class_<JointPD>(m, "JointPD")
      .def(py::init<py::object, bool, double>())
      .def("run", [](const JointPD& k, Terms& T, const Comp& c, py::handle m, py::handle r, py::handle st,
                     bool update) { return k.run(&T, &c, m, r, st, update); })
      .def("run_bare", [](const JointPD& k, py::handle m, py::handle r, py::handle st) {
        return k.run(nullptr, nullptr, m, r, st, false);
      })
      .def("own", &JointPD::own, py::arg("terms").none(true), py::arg("comp").none(true))
      .def("run_own", [](const JointPD& k, py::handle m, py::handle r, py::handle st) {
        return k.run(k.T, k.C, m, r, st, k.T != nullptr);
      });
}
