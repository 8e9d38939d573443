// compliant._native, the model terms: one Pinocchio pass per cycle (the same algorithms as
// compliant.control.terms, through Pinocchio's C++ templates instead of its Python bindings).
// The only unit of the module that includes Pinocchio: its model aggregate (Pinocchio 4 has no finer model
// header) and the five algorithm headers used. Pinocchio's own explicit instantiations
// (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION) live in libpinocchio, which this module does not link (see
// setup.py); each algorithm is instantiated once here, for double and the collection below.

#include "control.hpp"

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>

#include <Eigen/Cholesky>
#include <Eigen/LU>

namespace pin = pinocchio;

namespace {
// The joints the compiled terms accept (Terms' constructor refuses others), plus the mimic joint that
// Pinocchio's ModelTpl/DataTpl look for by type. Its algorithms visit every type of the model's joint
// collection, so these nine instead of the default's twenty-five (free-flyer, planar, spherical, helical,
// universal, composite ...) halve the unit's compile: 90 s of CPU instead of 177 s (g++ 12, -O3 -g0).
// The same algorithm code runs for the same joints, so the results are the same (tests/test_native.py).
template <typename _Scalar, int _Options>
struct ArmJointsTpl {
  typedef _Scalar Scalar;
  static constexpr int Options = _Options;
  typedef pin::JointModelRevoluteTpl<Scalar, Options, 0> JointModelRX;
  typedef pin::JointModelRevoluteTpl<Scalar, Options, 1> JointModelRY;
  typedef pin::JointModelRevoluteTpl<Scalar, Options, 2> JointModelRZ;
  typedef pin::JointModelRevoluteUnalignedTpl<Scalar, Options> JointModelRevoluteUnaligned;
  typedef pin::JointModelPrismaticTpl<Scalar, Options, 0> JointModelPX;
  typedef pin::JointModelPrismaticTpl<Scalar, Options, 1> JointModelPY;
  typedef pin::JointModelPrismaticTpl<Scalar, Options, 2> JointModelPZ;
  typedef pin::JointModelPrismaticUnalignedTpl<Scalar, Options> JointModelPrismaticUnaligned;
  typedef boost::variant<JointModelRX, JointModelRY, JointModelRZ, JointModelRevoluteUnaligned, JointModelPX,
                         JointModelPY, JointModelPZ, JointModelPrismaticUnaligned,
                         boost::recursive_wrapper<pin::JointModelMimicTpl<Scalar, Options, ArmJointsTpl>>>
      JointModelVariant;
  typedef pin::JointDataRevoluteTpl<Scalar, Options, 0> JointDataRX;
  typedef pin::JointDataRevoluteTpl<Scalar, Options, 1> JointDataRY;
  typedef pin::JointDataRevoluteTpl<Scalar, Options, 2> JointDataRZ;
  typedef pin::JointDataRevoluteUnalignedTpl<Scalar, Options> JointDataRevoluteUnaligned;
  typedef pin::JointDataPrismaticTpl<Scalar, Options, 0> JointDataPX;
  typedef pin::JointDataPrismaticTpl<Scalar, Options, 1> JointDataPY;
  typedef pin::JointDataPrismaticTpl<Scalar, Options, 2> JointDataPZ;
  typedef pin::JointDataPrismaticUnalignedTpl<Scalar, Options> JointDataPrismaticUnaligned;
  typedef boost::variant<JointDataRX, JointDataRY, JointDataRZ, JointDataRevoluteUnaligned, JointDataPX, JointDataPY,
                         JointDataPZ, JointDataPrismaticUnaligned,
                         boost::recursive_wrapper<pin::JointDataMimicTpl<Scalar, Options, ArmJointsTpl>>>
      JointDataVariant;
};
using Model = pin::ModelTpl<double, 0, ArmJointsTpl>;
using Data = pin::DataTpl<double, 0, ArmJointsTpl>;
}  // namespace

struct Terms::Pin {
  Model model;
  Data data;
  pin::FrameIndex fid = 0, fid_first = 0, tip_fid = 0;
};

namespace {
pin::SE3 se3(const RMat4& X) { return pin::SE3(Mat3(X.block<3, 3>(0, 0)), Vec3(X.block<3, 1>(0, 3))); }
}  // namespace

Vec3 rotation_log(const Mat3& R) { return pin::log3(R); }

Terms::Terms(const py::list& joints, const py::list& frames, CRefV armature, const Vec3& gravity, int mode,
             int frame_index, double sing_tol, double dls_damping, py::dict out, py::object tip_translation,
             py::object spring)
    : pin_(std::make_unique<Pin>()), mode_(static_cast<Mode>(mode)), sing_tol_(sing_tol),
      lam2_(dls_damping * dls_damping) {
  Model& model_ = pin_->model;
  pin::FrameIndex &fid_ = pin_->fid, &fid_first_ = pin_->fid_first, &tip_fid_ = pin_->tip_fid;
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
  pin_->data = Data(model_);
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

Terms::~Terms() = default;

double Terms::tool_length() const {
  static PyObject* const attr = PyUnicode_InternFromString("_tool_length");
  py::object v = get(robot_, attr);
  const double L = PyFloat_AsDouble(v.ptr());
  if (L == -1.0 && PyErr_Occurred()) throw py::error_already_set();
  return L;
}

void Terms::set_tool_length(double L) const {
  static PyObject* const name = PyUnicode_InternFromString("set_tool_length");
  py::object v = py::float_(L);
  PyObject* r = PyObject_CallMethodObjArgs(robot_.ptr(), name, v.ptr(), nullptr);
  if (r == nullptr) throw py::error_already_set();
  Py_DECREF(r);
}

void Terms::update(const CRefV& q_in, const CRefV& qd_in, const Vec6* f_e) {
  Model& model_ = pin_->model;
  Data& data_ = pin_->data;
  const pin::FrameIndex fid_ = pin_->fid, tip_fid_ = pin_->tip_fid;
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

VecN Terms::solve_J(const Vec6& b) {
  if (n_ > 6) return solve_redundant(b);
  const Mat6 Jm = J;
  Eigen::PartialPivLU<Mat6> lu(Jm);
  const Vec6 d = lu.matrixLU().diagonal().cwiseAbs();
  if (d.minCoeff() > sing_tol_ * d.maxCoeff()) {
    singular = false;
    const Vec6 x = lu.solve(b);  // evaluated as a Vec6, as before n > 6 was held: the same arithmetic
    return x;
  }
  singular = true;
  Mat6 A = Jm * Jm.transpose();
  A.diagonal().array() += lam2_;
  const Vec6 x = Jm.transpose() * A.llt().solve(b);
  return x;
}

// control/terms.py ModelTerms._solve_redundant: Cholesky of M (upper triangle) and of J M^-1 J^T
VecN Terms::solve_redundant(const Vec6& b) {
  using MatN = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxJoints, kMaxJoints>;
  using MatN6 = Eigen::Matrix<double, Eigen::Dynamic, 6, 0, kMaxJoints, 6>;
  const MatN Mu = M;
  Eigen::LLT<MatN, Eigen::Upper> llt(Mu);
  if (llt.info() == Eigen::Success) {
    const MatN6 X = llt.solve(J.transpose());  // M^-1 J^T
    const Mat6 A = J * X;                        // J M^-1 J^T
    Eigen::LLT<Mat6, Eigen::Upper> lltA(A);
    const Vec6 d = Mat6(lltA.matrixU()).diagonal().cwiseAbs();
    if (lltA.info() == Eigen::Success && d.minCoeff() > sing_tol_ * d.maxCoeff()) {
      singular = false;
      return X * lltA.solve(b);
    }
  }
  singular = true;
  Mat6 A = J * J.transpose();
  A.diagonal().array() += lam2_;
  return J.transpose() * A.llt().solve(b);
}

RMat4 Terms::frame_pose(int k) {
  Model& model_ = pin_->model;
  Data& data_ = pin_->data;
  const pin::FrameIndex fid_first_ = pin_->fid_first, tip_fid_ = pin_->tip_fid;
  const auto fid = static_cast<pin::FrameIndex>(fid_first_ + k);
  if (k < 0 || fid >= static_cast<pin::FrameIndex>(model_.nframes)) throw std::out_of_range("frame index");
  if (has_tip_) model_.frames[tip_fid_].placement.translation()[2] = tool_length();
  RMat4 X = pin::updateFramePlacement(model_, data_, fid).toHomogeneousMatrix();
  return X;
}
