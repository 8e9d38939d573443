// compliant._native, the control laws of thesis chapter 3 written out over Eigen fixed-size types, h_hat
// (Comp) and their bindings. Each kernel has a Python twin in compliant.control; tests/test_native.py
// checks they agree to rounding. No Pinocchio header here: the terms come from Terms (control_terms.cpp).

#include "control.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <optional>

namespace {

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
    e.tail<3>() = rotation_log(Rerr);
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

// The null-space posture of a redundant arm (control/nullspace.py, TaskSpaceController._joint_accel):
// y = J^-1 b (off: n = 6), or y = u_0 + J^+ (b - J u_0), u_0 = K_P,ns (q_0 - q) - K_D,ns qd (n > 6).
// q_0 is the controller's buffer (it takes the measured q at its first step), read every cycle.
struct NullSpace {
  bool ns_on = false;
  VecN ns_kp, ns_kd;
  py::object ns_q0_keep;
  const double* ns_q0 = nullptr;
  void posture(const CRefV& kp, const CRefV& kd, py::object q0) {
    static PyObject* const what = PyUnicode_InternFromString("posture q0");
    if (kp.size() != kd.size() || kp.size() < 7 || kp.size() > kMaxJoints)
      throw std::invalid_argument("compiled null-space posture: kp and kd need one value per joint of a 7.." +
                                  std::to_string(kMaxJoints) + "-joint arm");
    ns_q0 = data_of(q0, 1, kp.size(), 0, 'C', false, what);
    ns_q0_keep = q0;
    ns_kp = kp;
    ns_kd = kd;
    ns_on = true;
  }
  VecN joint_accel(Terms& T, const Vec6& b) const {
    if (!ns_on) return T.solve_J(b);
    const Eigen::Index n = T.n();
    if (n != ns_kp.size())
      throw std::invalid_argument("compiled null-space posture: gains for " + std::to_string(ns_kp.size()) +
                                  " joints, terms have " + std::to_string(n));
    const Eigen::Map<const Vec> q0(ns_q0, n);
    const VecN u0 = ns_kp.cwiseProduct(q0 - T.q) - ns_kd.cwiseProduct(T.qd);
    const Vec6 Ju0 = T.J * u0;
    return u0 + T.solve_J(b - Ju0);
  }
  // tau = M y + h, y = joint_accel(w - J_dot qd)  (eqs. 3.5, 3.11, 3.16)
  VecN tau_from_accel(Terms& T, const Vec6& w, const VecN& h) const {
    const VecN y = joint_accel(T, w - T.Jdqd);
    VecN tau = h;
    tau.noalias() += T.M.selfadjointView<Eigen::Upper>() * y;
    return tau;
  }
};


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
  if (T.n() < 6) throw std::invalid_argument("compiled task-space law: terms of " + std::to_string(T.n()) +
                                             " joints; J must have rank 6 (at least 6 joints)");
  if (!prepare(T, m, st, update, o, true)) return std::nullopt;
  std::optional<TaskStart> s(std::in_place, TaskStart{TaskIn(m, r, need_fd, need_S), Vec6(), Vec6()});
  if (!pose_error(s->in.p, s->in.R, T, o.rotvec, o.switch_below, s->e)) return std::nullopt;
  s->ed = s->in.v - T.V;
  return s;
}

// ---------------------------------------------------------------------------- the control laws
// Each run() returns the torque (n,), or None when the Python step must take this cycle (the terms
// are updated either way). The Python twin of each law is named beside it.
class Parallel : public Own, public NullSpace {  // eqs. 3.12-3.16, control/parallel.py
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

class Impedance : public Own, public NullSpace {  // eq. 3.11, control/impedance.py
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

class Hybrid : public Own, public NullSpace {  // eqs. 3.4-3.6, control/hybrid.py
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
    VecN y;
    if (jdot_selected_) y = joint_accel(T, C.toW(S.cwiseProduct(uC - C.toC(T.Jdqd))));
    else y = joint_accel(T, C.toW(S.cwiseProduct(uC)) - T.Jdqd);
    const Vec6 fd = C.toC(in.f_d);
    const Vec6 ef = fd - C.toC(in.f_e);
    integrate(i_f, o_.dt, nS.cwiseProduct(ef), gf_.lim, gf_.clamped);  // eq. 3.6
    const Vec6 F = nS.cwiseProduct(fd + gf_.kfp.cwiseProduct(ef) + gf_.kfi.cwiseProduct(Vec6(i_f)) -
                                   gf_.kfd.cwiseProduct(C.toC(T.V)));
    VecN h = comp.torque(T, in.f_e);
    h.noalias() += T.J.transpose() * C.toW(F);
    h.noalias() += T.M.selfadjointView<Eigen::Upper>() * y;
    count_step(st);
    return out(h);
  }

 private:
  Vec6 kp_, kd_;
  ForceG gf_;
  bool jdot_selected_;
  TaskOpts o_;
};

class Force : public Own, public NullSpace {  // eq. 3.3, control/force.py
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
class TaskPD : public Own, public NullSpace {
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
      .def("posture", &Law::posture)
      .def("run_own", [](const Law& k, py::handle m, py::handle r, py::handle st) {
        if (k.T == nullptr || k.C == nullptr) throw std::logic_error("run_own before own(terms, comp)");
        return k.run(*k.T, *k.C, m, r, st, true);
      });
}

}  // namespace

void bind_laws(py::module_& m) {
  using V6 = Eigen::Ref<const Vec6>;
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
