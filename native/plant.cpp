// compliant._plant: the physics substeps of one control period in C (sim/cell.py Cell.step's loop).
//
// Python's Cell.step does, per control period (n = control period / timestep):
//
//     for each of the n substeps:  qfrc_applied = friction correction + tool spring   (sim/forces.py)
//                                  mj_step   (the first one reuses the control instant's stages)
//     mj_forward                   (sensors and contacts at the control instant)
//
// `Substeps.run` does the same through MuJoCo's C API, without a Python call per substep.
// The arithmetic is that of sim/forces.py PlantForces.apply: u = K_u qvel, g = interp(u, U, G)
// (NumPy's interp, replicated: same search, same slope formula), qfrc = K^T diag(dF) g, then the
// spring dof -F(x) from the SpringTable (same formula). The matrix products are plain loops where
// NumPy calls BLAS (which may fuse multiply-adds), so the forces agree to round-off, not bit for bit
// (tests/test_plant_native.py).
//
// MuJoCo is not linked: its functions are looked up in the libmujoco the `mujoco` package loaded
// (dlopen of that file, dlsym), and the structs are read with the headers of the `mujoco` wheel this
// was built against. Both must be the same MuJoCo: the constructor refuses a runtime version other
// than the headers' and checks that the struct fields it uses sit where Python's views say they are.
//
// MuJoCo errors: MuJoCo's default handler prints and exits the process. The bindings turn an error
// into mujoco.FatalError by installing a thread-local log handler around each call that longjmps back
// to them; `run` does the same (the private _mjPRIVATE_setTlsLogHandler the bindings use, looked up
// like the rest), so an error in a substep raises mujoco.FatalError here too, as in the Python loop.
//
// The period on a second core: `start` hands the same period to a worker thread of this object and
// returns at once; `finish` waits for it (without the GIL) and returns or raises what `run` would.
// Between the two the caller's thread may run Python that does not touch this model or data (the
// runner writes the period's log row meanwhile). The worker is started at the first `start`, spins
// (yielding the core) for up to kIdleSpin after a period for the next one, then sleeps on a condition
// variable; it is joined when the object goes. The arithmetic is the same code on another thread:
// the results are bit for bit those of `run` (tests/test_plant_native.py).

#include <dlfcn.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <pthread.h>
#include <signal.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <csetjmp>
#include <memory>
#include <mutex>
#include <thread>
#include <cstdio>
#include <cstring>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include <mujoco/mujoco.h>

namespace py = pybind11;

namespace {

using StepFn = void (*)(const mjModel*, mjData*);
using SkipFn = void (*)(const mjModel*, mjData*, int, int);
using VersionFn = int (*)();
using ContactForceFn = void (*)(const mjModel*, const mjData*, int, mjtNum*);
using SetLogFn = mjfLogHandler (*)(mjfLogHandler);
using GetLogFn = mjfLogHandler (*)();

struct Api {
  StepFn step = nullptr, forward = nullptr, check_pos = nullptr, check_vel = nullptr, check_acc = nullptr;
  StepFn euler = nullptr, implicit = nullptr;
  SkipFn forward_skip = nullptr;
  VersionFn version = nullptr;
  ContactForceFn contact_force = nullptr;
  SetLogFn set_tls_log = nullptr;  // _mjPRIVATE_setTlsLogHandler: this thread's handler, returns the previous
  GetLogFn global_log = nullptr;   // _mjPRIVATE_getGlobalLogHandler
};

// The error interception of `Substeps::run` (see the header comment); nothing with a destructor may
// live across the setjmp.
thread_local std::jmp_buf error_jmp;
thread_local char error_msg[1200];
thread_local mjfLogHandler forward_log = nullptr;  // where warnings and info still go

void on_log(const mjLogMessage* msg) {
  if (msg->level != mjLOG_ERROR) {
    if (forward_log != nullptr) forward_log(msg);
    return;
  }
  std::snprintf(error_msg, sizeof error_msg, "%s: %s", msg->func != nullptr ? msg->func : "MuJoCo", msg->subject);
  std::longjmp(error_jmp, 1);
}

// Back to the handler and the jump target that were in place before guarded_period (a nested call's
// outer ones): on each of its exits.
void restore_handler(SetLogFn set_tls_log, mjfLogHandler prev, const std::jmp_buf outer_jmp,
                     mjfLogHandler outer_forward) {
  set_tls_log(prev);
  std::memcpy(error_jmp, outer_jmp, sizeof(std::jmp_buf));
  forward_log = outer_forward;
}

// mujoco.FatalError, raised from MuJoCoError (registered in the module init)
struct MuJoCoError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

template <class F>
F symbol(void* lib, const char* name) {
  void* p = dlsym(lib, name);
  if (!p) throw std::runtime_error(std::string("libmujoco has no symbol ") + name);
  return reinterpret_cast<F>(p);
}

Api load_api(const std::string& path) {
  void* lib = dlopen(path.c_str(), RTLD_NOW | RTLD_NOLOAD);  // the copy the bindings loaded
  if (!lib) lib = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!lib) throw std::runtime_error("cannot open " + path + ": " + dlerror());
  Api a;
  a.step = symbol<StepFn>(lib, "mj_step");
  a.forward = symbol<StepFn>(lib, "mj_forward");
  a.forward_skip = symbol<SkipFn>(lib, "mj_forwardSkip");
  a.check_pos = symbol<StepFn>(lib, "mj_checkPos");
  a.check_vel = symbol<StepFn>(lib, "mj_checkVel");
  a.check_acc = symbol<StepFn>(lib, "mj_checkAcc");
  a.euler = symbol<StepFn>(lib, "mj_Euler");
  a.implicit = symbol<StepFn>(lib, "mj_implicit");
  a.version = symbol<VersionFn>(lib, "mj_version");
  a.contact_force = symbol<ContactForceFn>(lib, "mj_contactForce");
  a.set_tls_log = symbol<SetLogFn>(lib, "_mjPRIVATE_setTlsLogHandler");
  a.global_log = symbol<GetLogFn>(lib, "_mjPRIVATE_getGlobalLogHandler");
  return a;
}

std::vector<double> copy_array(const py::array_t<double, py::array::c_style | py::array::forcecast>& a,
                               py::ssize_t rows, py::ssize_t cols, const char* name) {
  bool ok = cols < 0 ? (a.ndim() == 1 && a.shape(0) == rows) : (a.ndim() == 2 && a.shape(0) == rows && a.shape(1) == cols);
  if (!ok) throw std::invalid_argument(std::string(name) + " has the wrong shape");
  return std::vector<double>(a.data(), a.data() + a.size());
}

// NumPy's interp (numpy/_core/src/multiarray/compiled_base.c, arr_interp) for one x on ascending xp,
// slopes not precomputed (NumPy precomputes them only when there are more x than table points).
double np_interp(double x, const std::vector<double>& xp, const std::vector<double>& fp) {
  const std::size_t n = xp.size();
  if (x > xp[n - 1]) return fp[n - 1];
  if (x < xp[0]) return fp[0];
  if (std::isnan(x)) return x;
  // largest j with xp[j] <= x (NumPy's binary_search_with_guess returns the same index)
  std::size_t lo = 0, hi = n;
  while (hi - lo > 1) {
    std::size_t mid = lo + (hi - lo) / 2;
    if (xp[mid] <= x) lo = mid; else hi = mid;
  }
  const std::size_t j = lo;
  if (j == n - 1) return fp[j];
  if (xp[j] == x) return fp[j];
  const double slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
  double r = slope * (x - xp[j]) + fp[j];
  if (std::isnan(r)) {
    r = slope * (x - xp[j + 1]) + fp[j + 1];
    if (std::isnan(r) && fp[j] == fp[j + 1]) r = fp[j];
  }
  return r;
}

constexpr int kMuJoCoFailed = 1, kSpringFailed = 2;  // Substeps::guarded_period's failures

// The worker's hand-over (Substeps::start / finish). Polling first: a period is 0.1-0.4 ms of work,
// and waking a sleeping thread costs tens of microseconds on a virtual machine; past these windows
// the waiting side sleeps on the condition variable instead of burning the core.
#ifndef COMPLIANT_IDLE_SPIN_US
#define COMPLIANT_IDLE_SPIN_US 2000
#endif
#ifndef COMPLIANT_DONE_SPIN_US
#define COMPLIANT_DONE_SPIN_US 20000
#endif
constexpr auto kIdleSpin = std::chrono::microseconds(COMPLIANT_IDLE_SPIN_US);  // worker: wait for the next period
constexpr auto kDoneSpin = std::chrono::microseconds(COMPLIANT_DONE_SPIN_US);  // caller: wait for the period to end

// One period in flight between the caller and the worker: the job, its result, the hand-over.
struct Handover {
  std::mutex mu;
  std::condition_variable cv;
  enum State { kIdle, kJob, kDone, kStop };
  std::atomic<int> state{kIdle};
  std::atomic<long> tid{0};  // the worker's kernel thread id, once it runs (Substeps.worker_tid)
  bool reuse = false;  // the job
  int contacts = 0, failed = 0;  // its result
  std::string message;  // error_msg of the worker's thread, when failed

  void put(int s) {  // under the mutex, so a waiter between its check and its sleep cannot miss it
    {
      std::lock_guard<std::mutex> lk(mu);
      state.store(s, std::memory_order_release);
    }
    cv.notify_all();
  }
  template <class Pred, class Dur>
  void wait(Pred pred, Dur spin) {  // poll (yielding) for up to `spin`, then sleep until pred()
    const auto until = std::chrono::steady_clock::now() + spin;
    while (!pred()) {
      if (std::chrono::steady_clock::now() > until) {
        std::unique_lock<std::mutex> lk(mu);
        cv.wait(lk, pred);
        return;
      }
      std::this_thread::yield();
    }
  }
};

class Substeps {
 public:
  // model, data: the mujoco.MjModel and MjData (their _address is the C struct; both are kept referenced);
  // lib: path of the libmujoco the bindings use;
  // qpos, qvel, qfrc: the Python views of d.qpos, d.qvel, d.qfrc_applied (checked against the struct);
  // Ku (m, nv), KTdF (nv, m), U, G: the friction correction of sim/forces.py (m = 0: no friction);
  // spring_q, spring_v: the slide joint's qpos / dof address; spring_f, spring_h: SpringTable.forces, .h;
  // substeps: physics steps per control period.
  Substeps(py::object model, py::object data, const std::string& lib, py::array qpos, py::array qvel,
           py::array qfrc, py::array_t<double, py::array::c_style | py::array::forcecast> Ku,
           py::array_t<double, py::array::c_style | py::array::forcecast> KTdF,
           py::array_t<double, py::array::c_style | py::array::forcecast> U,
           py::array_t<double, py::array::c_style | py::array::forcecast> G, int spring_q, int spring_v,
           py::array_t<double, py::array::c_style | py::array::forcecast> spring_f, double spring_h, int substeps)
      : api_(load_api(lib)),
        model_(model),  // held: the mjModel / mjData stay alive as long as this object does
        data_(data),
        m_(reinterpret_cast<mjModel*>(model.attr("_address").cast<std::uintptr_t>())),
        d_(reinterpret_cast<mjData*>(data.attr("_address").cast<std::uintptr_t>())) {
    if (api_.version() != mjVERSION_HEADER)
      throw std::runtime_error("MuJoCo " + std::to_string(api_.version()) + " is loaded, this was built against " +
                               std::to_string(mjVERSION_HEADER));
    if (static_cast<void*>(d_->qpos) != qpos.mutable_data() || static_cast<void*>(d_->qvel) != qvel.mutable_data() ||
        static_cast<void*>(d_->qfrc_applied) != qfrc.mutable_data() || qvel.size() != m_->nv || qpos.size() != m_->nq)
      throw std::runtime_error("mjData's layout differs from the headers this was built against");
    nv_ = m_->nv;
    const py::ssize_t nf = Ku.ndim() == 2 ? Ku.shape(0) : 0;
    nf_ = static_cast<int>(nf);
    if (nf_ > 0) {
      Ku_ = copy_array(Ku, nf, nv_, "Ku");
      KTdF_ = copy_array(KTdF, nv_, nf, "KTdF");
      U_ = copy_array(U, U.shape(0), -1, "U");
      G_ = copy_array(G, U.shape(0), -1, "G");
      if (U_.size() < 2) throw std::invalid_argument("U needs at least 2 points");
    }
    u_.assign(nf_, 0.0);
    g_.assign(nf_, 0.0);
    if (spring_q < 0 || spring_q >= m_->nq || spring_v < 0 || spring_v >= nv_)
      throw std::invalid_argument("spring address out of range");
    sq_ = spring_q;
    sv_ = spring_v;
    sf_ = copy_array(spring_f, spring_f.shape(0), -1, "spring_f");
    if (sf_.size() < 2 || !(spring_h > 0)) throw std::invalid_argument("spring table needs >= 2 points and h > 0");
    sh_ = spring_h;
    if (substeps < 1) throw std::invalid_argument("substeps must be >= 1");
    n_ = substeps;
    const int integ = m_->opt.integrator;
    integrate_ = integ == mjINT_EULER ? api_.euler : (integ == mjINT_IMPLICIT || integ == mjINT_IMPLICITFAST) ? api_.implicit : nullptr;
  }

  // One control period. reuse: the state is the one the last mj_forward saw (Cell._fwd_time == d.time).
  // Returns the number of substeps that ended with a contact (d.ncon > 0), as Cell.step counts them.
  int run(bool reuse) {
    idle("run");
    int contacts = 0;
    int failed;
    {
      py::gil_scoped_release nogil;  // MuJoCo's own arrays only: other Python threads may run meanwhile
      failed = timed_period(reuse, &contacts);
    }
    raise_failure(failed, error_msg);
    return contacts;
  }

  // `run` on the worker thread (see the header comment): the period starts, this returns at once.
  // Nothing may touch this model or data until `finish`.
  void start(bool reuse) {
    if (pending_) throw std::logic_error("Substeps.start: the period started before was not finished");
    if (!worker_ || owner_ != getpid()) {
      if (worker_) abandon_worker();  // a forked child
      sync_ = std::make_unique<Handover>();
      owner_ = getpid();
      sigset_t all, old;  // the worker inherits a full mask: signals go to the Python threads
      sigfillset(&all);
      pthread_sigmask(SIG_SETMASK, &all, &old);
      try {
        worker_ = std::make_unique<std::thread>(&Substeps::work, this);
      } catch (...) {
        pthread_sigmask(SIG_SETMASK, &old, nullptr);
        throw;
      }
      pthread_sigmask(SIG_SETMASK, &old, nullptr);
    }
    sync_->reuse = reuse;
    pending_ = true;
    sync_->put(Handover::kJob);
  }

  // Waits for the period `start` began; returns its substeps in contact, or raises as `run` does.
  int finish() {
    if (!pending_) throw std::logic_error("Substeps.finish: no period was started");
    if (owner_ != getpid()) {  // forked with a period in flight: the worker that had it is the parent's
      pending_ = false;
      throw std::logic_error("Substeps.finish: the period was started in the parent process of this fork");
    }
    Handover& h = *sync_;
    {
      py::gil_scoped_release nogil;  // other Python threads (the log writer) may run meanwhile
      h.wait([&h] { return h.state.load(std::memory_order_acquire) == Handover::kDone; }, kDoneSpin);
    }
    pending_ = false;
    h.state.store(Handover::kIdle, std::memory_order_relaxed);
    raise_failure(h.failed, h.message.c_str());
    return h.contacts;
  }

  bool pending() const { return pending_; }

  // The worker's kernel thread id (0 before the first start; the tests watch it go)
  long worker_tid() const {
    if (!worker_ || owner_ != getpid()) return 0;
    while (sync_->tid.load(std::memory_order_acquire) == 0) std::this_thread::yield();  // set as it starts
    return sync_->tid.load(std::memory_order_acquire);
  }

  // Refuses a call that would touch the model or data while the worker steps them.
  void idle(const char* what) const {
    if (pending_)
      throw std::logic_error(std::string("Substeps.") + what + ": a period is in flight on the physics thread (call finish first)");
  }

  ~Substeps() {
    if (worker_ && owner_ == getpid()) {
      auto ended = [this] { return sync_->state.load(std::memory_order_acquire) != Handover::kJob; };
      if (!ended() && PyGILState_Check()) {  // a period in flight may call a Python MuJoCo callback (mjcb_*,
        py::gil_scoped_release nogil;          // a Python warning handler): it needs the GIL to end
        sync_->wait(ended, kDoneSpin);
      } else {
        sync_->wait(ended, kDoneSpin);
      }
      sync_->put(Handover::kStop);
      worker_->join();
    } else if (worker_) {
      abandon_worker();
    }
  }
  Substeps(const Substeps&) = delete;
  Substeps& operator=(const Substeps&) = delete;

  // PlantForces.apply alone (for the tests): qfrc_applied from the current qpos, qvel.
  void apply() {
    idle("apply");
    check_deflection(d_->qpos[sq_]);
    apply_forces();
  }

  void apply_forces() {  // apply() without the check (guarded_period checks first)
    double* qfrc = d_->qfrc_applied;
    if (nf_ > 0) {
      const double* qvel = d_->qvel;
      for (int i = 0; i < nf_; ++i) {
        const double* row = &Ku_[static_cast<std::size_t>(i) * nv_];
        double s = 0.0;
        for (int j = 0; j < nv_; ++j) s += row[j] * qvel[j];
        u_[i] = s;
        g_[i] = np_interp(s, U_, G_);
      }
      for (int j = 0; j < nv_; ++j) {
        const double* row = &KTdF_[static_cast<std::size_t>(j) * nf_];
        double s = 0.0;
        for (int i = 0; i < nf_; ++i) s += row[i] * g_[i];
        qfrc[j] = s;
      }
    }
    qfrc[sv_] = -spring_force(d_->qpos[sq_]);
  }

  // SpringTable.force (a non-finite deflection raises ValueError, as there)
  double spring(double x) const {
    check_deflection(x);
    return spring_force(x);
  }

  // The substeps and the control instant's mj_forward under this thread's error handler; returns 0,
  // kMuJoCoFailed (error_msg holds MuJoCo's message) or kSpringFailed. No automatic object with a
  // destructor lives here (longjmp), and nothing here throws.
  int guarded_period(bool reuse, int* contacts) {
    const int flags = m_->opt.disableflags;
    // a call nested in a MuJoCo callback (none is set by this project) keeps the outer call's jump
    // target and forwarding: both are saved here and put back on every exit
    std::jmp_buf outer_jmp;
    std::memcpy(outer_jmp, error_jmp, sizeof outer_jmp);
    const mjfLogHandler outer_forward = forward_log;
    const mjfLogHandler prev = api_.set_tls_log(&on_log);
    if (prev != &on_log) forward_log = prev != nullptr ? prev : api_.global_log();
    if (setjmp(error_jmp) != 0) {
      restore_handler(api_.set_tls_log, prev, outer_jmp, outer_forward);
      return kMuJoCoFailed;
    }
    m_->opt.disableflags = flags | mjDSBL_SENSOR;  // no sensor stage inside the substeps (sim/cell.py)
    for (int k = 0; k < n_; ++k) {
      if (!std::isfinite(d_->qpos[sq_])) {
        spring_message(d_->qpos[sq_]);
        restore_handler(api_.set_tls_log, prev, outer_jmp, outer_forward);
        return kSpringFailed;
      }
      apply_forces();
      if (k == 0 && reuse && integrate_) {  // Cell._step_after_forward
        api_.check_pos(m_, d_);
        api_.check_vel(m_, d_);
        api_.forward_skip(m_, d_, mjSTAGE_VEL, 1);
        api_.check_acc(m_, d_);
        integrate_(m_, d_);
      } else {
        api_.step(m_, d_);
      }
      *contacts += d_->ncon > 0;
    }
    m_->opt.disableflags = flags;
    api_.forward(m_, d_);
    restore_handler(api_.set_tls_log, prev, outer_jmp, outer_forward);
    return 0;
  }

  // guarded_period, its wall time added to the periods' count and total (`timing`), the disable flags
  // put back on every path (an error may leave the sensor stage off); run and the worker call this
  int timed_period(bool reuse, int* contacts) {
    const int flags = m_->opt.disableflags;
    const auto t0 = std::chrono::steady_clock::now();
    const int failed = guarded_period(reuse, contacts);
    m_->opt.disableflags = flags;
    period_ns_ += std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count();
    ++periods_;
    return failed;
  }

  // (periods run, their total wall time [s]) by run or the worker: MuJoCo's own cost of the periods
  py::tuple timing() const {
    idle("timing");
    return py::make_tuple(periods_, 1e-9 * static_cast<double>(period_ns_));
  }

  // The worker thread: one period per kJob, with its own thread-local error handler (guarded_period).
  void work() {
    Handover& h = *sync_;
    h.tid.store(static_cast<long>(syscall(SYS_gettid)), std::memory_order_release);
    pthread_setname_np(pthread_self(), "compliant-phys");  // as `top -H` and /proc show it
    for (;;) {
      h.wait([&h] {
        const int st = h.state.load(std::memory_order_acquire);
        return st == Handover::kJob || st == Handover::kStop;
      }, kIdleSpin);
      if (h.state.load(std::memory_order_acquire) == Handover::kStop) return;
      int contacts = 0;
      const int failed = timed_period(h.reuse, &contacts);
      h.contacts = contacts;
      h.failed = failed;
      if (failed) h.message = error_msg;  // this thread's message
      h.put(Handover::kDone);
    }
  }

  static void check_deflection(double x) {  // ValueError for a non-finite deflection
    if (!std::isfinite(x)) {
      spring_message(x);
      throw std::domain_error(error_msg);
    }
  }

  // mujoco.FatalError or ValueError for a failed period (guarded_period's code, its message)
  static void raise_failure(int failed, const char* message) {
    if (failed == kMuJoCoFailed) throw MuJoCoError(message);
    if (failed == kSpringFailed) throw std::domain_error(message);
  }

  // In a forked child the worker and its hand-over are the parent's (the lock may be held there):
  // let go of them without touching either.
  void abandon_worker() {
    worker_.release();
    sync_.release();
  }

  static void spring_message(double x) {
    std::snprintf(error_msg, sizeof error_msg, "tool spring deflection x = %g m is not finite: the simulation diverged", x);
  }

  double spring_force(double x) const {
    if (x <= 0.0) return 0.0;
    const double u = x / sh_;
    const long n = static_cast<long>(sf_.size());
    if (!(u < static_cast<double>(n - 1))) return sf_[n - 1];  // before the cast: a huge u does not fit a long
    const long i = static_cast<long>(u);  // <= n - 2
    const double f0 = sf_[i];
    return f0 + (u - static_cast<double>(i)) * (sf_[i + 1] - f0);
  }

  // Cell.contact: the force of geom `plate` on geom `ball` summed over their contacts, in W [N] (f_W),
  // and the last contact's position (p_W); returns whether they touch. mj_contactForce gives the force
  // on geom[1] from geom[0] in the contact frame (rows of `frame` are its axes in W).
  bool contact(int ball, int plate, py::array_t<double, py::array::c_style> f_W, py::array_t<double, py::array::c_style> p_W) {
    idle("contact");
    if (f_W.size() != 3 || p_W.size() != 3) throw std::invalid_argument("f_W and p_W must hold 3 values");
    double* f = f_W.mutable_data();
    double* p = p_W.mutable_data();
    f[0] = f[1] = f[2] = 0.0;
    bool touching = false;
    mjtNum f6[6];
    for (int i = 0; i < d_->ncon; ++i) {
      const mjContact& c = d_->contact[i];
      const int g1 = c.geom[0], g2 = c.geom[1];
      if (!((g1 == ball && g2 == plate) || (g1 == plate && g2 == ball))) continue;
      api_.contact_force(m_, d_, i, f6);
      const double s = g2 == ball ? 1.0 : -1.0;
      for (int r = 0; r < 3; ++r)  // frame^T f6[:3], the same three products and sums as NumPy's
        f[r] += s * (c.frame[r] * f6[0] + c.frame[3 + r] * f6[1] + c.frame[6 + r] * f6[2]);
      p[0] = c.pos[0];
      p[1] = c.pos[1];
      p[2] = c.pos[2];
      touching = true;
    }
    return touching;
  }

  // Cell.write's actuators: ctrl addresses and torque limits of robot 1 and robot 2 (empty: no robot 2);
  // limits: clip to +-tau_max (CellConfig.torque_limits); sat1, sat2: the int64 saturation counters.
  void set_actuators(std::vector<int> a1, std::vector<double> max1, std::vector<int> a2, std::vector<double> max2,
                     bool limits, py::array sat1, py::array sat2) {
    idle("set_actuators");
    for (const py::array* c : {&sat1, &sat2})  // counted in place: the caller's own arrays, never a converted copy
      if (!c->dtype().is(py::dtype::of<std::int64_t>()) || c->ndim() != 1 || !c->writeable() ||
          !(c->flags() & py::array::c_style))
        throw std::invalid_argument("the saturation counters must be writeable int64 vectors");
    if (a1.size() != max1.size() || a2.size() != max2.size() || sat1.size() != static_cast<py::ssize_t>(a1.size()) ||
        sat2.size() != static_cast<py::ssize_t>(a2.size()))
      throw std::invalid_argument("actuator addresses, limits and counters must have matching sizes");
    for (int a : a1) if (a < 0 || a >= m_->nu) throw std::invalid_argument("actuator address out of range");
    for (int a : a2) if (a < 0 || a >= m_->nu) throw std::invalid_argument("actuator address out of range");
    a1_ = std::move(a1); a2_ = std::move(a2); max1_ = std::move(max1); max2_ = std::move(max2);
    limits_ = limits;
    sat1_ = py::reinterpret_borrow<py::array_t<std::int64_t, py::array::c_style>>(sat1);
    sat2_ = py::reinterpret_borrow<py::array_t<std::int64_t, py::array::c_style>>(sat2);
  }

  // Cell.write for the common case: float64 arrays of the right size with a finite sum (Cell.write's
  // check, `_check.vec`: the same sum in the same order). Returns false, having written nothing, for
  // anything else (tau2 given without robot 2, other types, non-finite values): the Python path then
  // takes the call and raises its errors.
  bool write(py::handle tau1, py::handle tau2) {
    idle("write");
    const double* t1 = torque(tau1, a1_.size());
    const double* t2 = tau2.is_none() ? nullptr : torque(tau2, a2_.size());
    if ((!tau1.is_none() && !t1) || (!tau2.is_none() && (!t2 || a2_.empty()))) return false;
    if (t1) put(t1, a1_, max1_, sat1_);
    if (t2) put(t2, a2_, max2_, sat2_);
    return true;
  }

  // Cell._sample's sensors (sim/sensors.py): encoder qpos addresses and resolutions of each arm (robot 2
  // empty: none), quantize; the F/T: sensordata address of the force-torque pair, bias, noise std,
  // range and resolution per channel (the counts path; the WAGO path stays in Python).
  void set_sensors(std::vector<int> q1, std::vector<double> res1, std::vector<int> q2, std::vector<double> res2,
                   bool quantize, int ft, std::vector<double> bias, std::vector<double> noise_std,
                   std::vector<double> range, std::vector<double> res) {
    idle("set_sensors");
    if (q1.size() != res1.size() || q2.size() != res2.size() || bias.size() != 6 || noise_std.size() != 6 ||
        range.size() != 6 || res.size() != 6)
      throw std::invalid_argument("sensor addresses and parameters have the wrong sizes");
    for (int a : q1) if (a < 0 || a >= m_->nq) throw std::invalid_argument("encoder address out of range");
    for (int a : q2) if (a < 0 || a >= m_->nq) throw std::invalid_argument("encoder address out of range");
    if (ft < 0 || ft + 6 > m_->nsensordata) throw std::invalid_argument("F/T sensordata address out of range");
    enc_ = {std::move(q1), std::move(res1), {}};
    enc2_ = {std::move(q2), std::move(res2), {}};
    for (Enc* e : {&enc_, &enc2_}) {
      e->inv.resize(e->res.size());
      for (std::size_t j = 0; j < e->res.size(); ++j) e->inv[j] = 1.0 / e->res[j];
    }
    quantize_ = quantize;
    ft_ = ft;
    bias_ = std::move(bias); std_ = std::move(noise_std); range_ = std::move(range); res_ = std::move(res);
    inv_res_.resize(6);
    for (int j = 0; j < 6; ++j) inv_res_[j] = 1.0 / res_[j];
    sensors_ = true;
  }

  // Encoders.read of both arms and FTSensor.measure of the transducer's wrench (no latency): the same
  // operations in the same order. noise: the sample's 6 standard normal draws (FTSensor.noise_row), or
  // None without noise. Returns (q1, q2 or None, wrench, raw counts, status), read-only arrays.
  py::tuple sample(py::handle noise) {
    idle("sample");
    if (!sensors_) throw std::runtime_error("set_sensors was not called");
    const double* nz = nullptr;
    py::array noise_arr;
    if (!noise.is_none()) {
      noise_arr = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(noise);
      if (!noise_arr || noise_arr.size() != 6) throw std::invalid_argument("noise must hold 6 values");
      nz = static_cast<const double*>(noise_arr.data());
    }
    py::object q1 = encoders(enc_), q2 = enc2_.adr.empty() ? py::none() : py::object(encoders(enc2_));
    double w[6];
    const double* sd = d_->sensordata + ft_;
    for (int j = 0; j < 6; ++j) {
      w[j] = -sd[j] + bias_[j];
      if (nz) w[j] += nz[j] * std_[j];
    }
    int status = 0;
    for (int j = 0; j < 6; ++j) {
      if (std::fabs(w[j]) >= range_[j]) {
        status |= 1 << j;
        w[j] = std::min(std::max(w[j], -range_[j]), range_[j]);
      }
    }
    py::array_t<double> out(6);
    py::array_t<std::int64_t> raw(6);
    double* o = out.mutable_data();
    std::int64_t* r = raw.mutable_data();
    for (int j = 0; j < 6; ++j) {
      const double c = std::nearbyint(w[j] * inv_res_[j]);
      r[j] = static_cast<std::int64_t>(c);
      o[j] = c * res_[j];
    }
    read_only(out);
    read_only(raw);
    return py::make_tuple(q1, q2, out, raw, status);
  }

  bool reuses() const { return integrate_ != nullptr; }

 private:
  Api api_;
  py::object model_, data_;
  mjModel* m_;
  mjData* d_;
  int nv_ = 0, nf_ = 0, sq_ = 0, sv_ = 0, n_ = 1;
  std::vector<double> Ku_, KTdF_, U_, G_, u_, g_, sf_;
  double sh_ = 1.0;
  StepFn integrate_ = nullptr;
  struct Enc {
    std::vector<int> adr;
    std::vector<double> res, inv;
  };
  Enc enc_, enc2_;
  bool quantize_ = true, sensors_ = false;
  int ft_ = 0;
  std::vector<double> bias_, std_, range_, res_, inv_res_;
  std::unique_ptr<Handover> sync_;  // start / finish: the worker and its hand-over (made at the first start)
  std::unique_ptr<std::thread> worker_;
  pid_t owner_ = 0;  // the process that started the worker
  bool pending_ = false;  // a period was started and not finished
  long long periods_ = 0, period_ns_ = 0;  // timed_period's count and total

  static void read_only(py::array& a) {
    py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  }

  py::array_t<double> encoders(const Enc& e) const {  // Encoders.read: rint(q / res) * res
    py::array_t<double> q(static_cast<py::ssize_t>(e.adr.size()));
    double* p = q.mutable_data();
    for (std::size_t j = 0; j < e.adr.size(); ++j) {
      const double v = d_->qpos[e.adr[j]];
      p[j] = quantize_ ? std::nearbyint(v * e.inv[j]) * e.res[j] : v;
    }
    read_only(q);
    return q;
  }
  std::vector<int> a1_, a2_;
  std::vector<double> max1_, max2_;
  bool limits_ = true;
  py::array_t<std::int64_t, py::array::c_style> sat1_, sat2_;

  static const double* torque(py::handle h, std::size_t n) {
    if (h.is_none() || !py::isinstance<py::array>(h)) return nullptr;
    auto a = py::reinterpret_borrow<py::array>(h);
    if (!a.dtype().is(py::dtype::of<double>()) || a.ndim() != 1 || a.shape(0) != static_cast<py::ssize_t>(n) ||
        !(a.flags() & py::array::c_style))
      return nullptr;
    const double* p = static_cast<const double*>(a.data());
    double sum = 0.0;  // NumPy's sum of < 8 values: in order
    for (std::size_t j = 0; j < n; ++j) sum += p[j];
    return std::isfinite(sum) ? p : nullptr;
  }

  void put(const double* tau, const std::vector<int>& act, const std::vector<double>& tmax,
           py::array_t<std::int64_t, py::array::c_style>& sat) {
    std::int64_t* count = sat.mutable_data();
    for (std::size_t j = 0; j < act.size(); ++j) {
      double v = tau[j];
      if (limits_) {  // min(max(tau, -tau_max), tau_max), counting the clipped joints
        if (v > tmax[j]) { v = tmax[j]; ++count[j]; }
        else if (v < -tmax[j]) { v = -tmax[j]; ++count[j]; }
      }
      d_->ctrl[act[j]] = v;
    }
  }
};

}  // namespace

PYBIND11_MODULE(_plant, mod) {
  mod.doc() = "The physics substeps of one control period through MuJoCo's C API (native/plant.cpp).";
  mod.attr("MUJOCO_HEADER_VERSION") = mjVERSION_HEADER;
  static py::handle fatal = py::object(py::module_::import("mujoco").attr("FatalError")).release();  // kept for the process
  py::register_local_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const MuJoCoError& e) {
      PyErr_SetString(fatal.ptr(), e.what());
    }
  });
  py::class_<Substeps>(mod, "Substeps")
      .def(py::init<py::object, py::object, const std::string&, py::array, py::array, py::array,
                    py::array_t<double, py::array::c_style | py::array::forcecast>,
                    py::array_t<double, py::array::c_style | py::array::forcecast>,
                    py::array_t<double, py::array::c_style | py::array::forcecast>,
                    py::array_t<double, py::array::c_style | py::array::forcecast>, int, int,
                    py::array_t<double, py::array::c_style | py::array::forcecast>, double, int>(),
           py::arg("model"), py::arg("data"), py::arg("lib"), py::arg("qpos"), py::arg("qvel"), py::arg("qfrc"),
           py::arg("Ku"), py::arg("KTdF"), py::arg("U"), py::arg("G"), py::arg("spring_q"), py::arg("spring_v"),
           py::arg("spring_f"), py::arg("spring_h"), py::arg("substeps"))
      .def("run", &Substeps::run, py::arg("reuse"))
      .def("start", &Substeps::start, py::arg("reuse"))
      .def("finish", &Substeps::finish)
      .def_property_readonly("pending", &Substeps::pending)
      .def_property_readonly("timing", &Substeps::timing)
      .def_property_readonly("worker_tid", &Substeps::worker_tid)
      .def("apply", &Substeps::apply)
      .def("spring", &Substeps::spring, py::arg("x"))
      .def("set_actuators", &Substeps::set_actuators, py::arg("a1"), py::arg("max1"), py::arg("a2"), py::arg("max2"),
           py::arg("limits"), py::arg("sat1"), py::arg("sat2"))
      .def("write", &Substeps::write, py::arg("tau1"), py::arg("tau2"))
      .def("set_sensors", &Substeps::set_sensors, py::arg("q1"), py::arg("res1"), py::arg("q2"), py::arg("res2"),
           py::arg("quantize"), py::arg("ft"), py::arg("bias"), py::arg("noise_std"), py::arg("range"), py::arg("res"))
      .def("sample", &Substeps::sample, py::arg("noise"))
      .def("contact", &Substeps::contact, py::arg("ball"), py::arg("plate"), py::arg("f_W"), py::arg("p_W"))
      .def_property_readonly("reuses", &Substeps::reuses);
}
