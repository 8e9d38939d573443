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

#include <dlfcn.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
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

struct Api {
  StepFn step = nullptr, forward = nullptr, check_pos = nullptr, check_vel = nullptr, check_acc = nullptr;
  StepFn euler = nullptr, implicit = nullptr;
  SkipFn forward_skip = nullptr;
  VersionFn version = nullptr;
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

class Substeps {
 public:
  // model, data: MjModel._address, MjData._address; lib: path of the libmujoco the bindings use;
  // qpos, qvel, qfrc: the Python views of d.qpos, d.qvel, d.qfrc_applied (checked against the struct);
  // Ku (m, nv), KTdF (nv, m), U, G: the friction correction of sim/forces.py (m = 0: no friction);
  // spring_q, spring_v: the slide joint's qpos / dof address; spring_f, spring_h: SpringTable.forces, .h;
  // substeps: physics steps per control period.
  Substeps(std::uintptr_t model, std::uintptr_t data, const std::string& lib, py::array qpos, py::array qvel,
           py::array qfrc, py::array_t<double, py::array::c_style | py::array::forcecast> Ku,
           py::array_t<double, py::array::c_style | py::array::forcecast> KTdF,
           py::array_t<double, py::array::c_style | py::array::forcecast> U,
           py::array_t<double, py::array::c_style | py::array::forcecast> G, int spring_q, int spring_v,
           py::array_t<double, py::array::c_style | py::array::forcecast> spring_f, double spring_h, int substeps)
      : api_(load_api(lib)), m_(reinterpret_cast<mjModel*>(model)), d_(reinterpret_cast<mjData*>(data)) {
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
    py::gil_scoped_release nogil;  // MuJoCo's own arrays only: other Python threads may run meanwhile
    const int flags = m_->opt.disableflags;
    m_->opt.disableflags = flags | mjDSBL_SENSOR;  // no sensor stage inside the substeps (sim/cell.py)
    int contacts = 0;
    for (int k = 0; k < n_; ++k) {
      apply();
      if (k == 0 && reuse && integrate_) {  // Cell._step_after_forward
        api_.check_pos(m_, d_);
        api_.check_vel(m_, d_);
        api_.forward_skip(m_, d_, mjSTAGE_VEL, 1);
        api_.check_acc(m_, d_);
        integrate_(m_, d_);
      } else {
        api_.step(m_, d_);
      }
      contacts += d_->ncon > 0;
    }
    m_->opt.disableflags = flags;
    api_.forward(m_, d_);
    return contacts;
  }

  // PlantForces.apply alone (for the tests): qfrc_applied from the current qpos, qvel.
  void apply() {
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
    qfrc[sv_] = -spring(d_->qpos[sq_]);
  }

  // SpringTable.force
  double spring(double x) const {
    if (x <= 0.0) return 0.0;
    const double u = x / sh_;
    const long i = static_cast<long>(u);
    const long n = static_cast<long>(sf_.size());
    if (i >= n - 1) return sf_[n - 1];
    const double f0 = sf_[i];
    return f0 + (u - static_cast<double>(i)) * (sf_[i + 1] - f0);
  }

  bool reuses() const { return integrate_ != nullptr; }

 private:
  Api api_;
  mjModel* m_;
  mjData* d_;
  int nv_ = 0, nf_ = 0, sq_ = 0, sv_ = 0, n_ = 1;
  std::vector<double> Ku_, KTdF_, U_, G_, u_, g_, sf_;
  double sh_ = 1.0;
  StepFn integrate_ = nullptr;
};

}  // namespace

PYBIND11_MODULE(_plant, mod) {
  mod.doc() = "The physics substeps of one control period through MuJoCo's C API (native/plant.cpp).";
  mod.attr("MUJOCO_HEADER_VERSION") = mjVERSION_HEADER;
  py::class_<Substeps>(mod, "Substeps")
      .def(py::init<std::uintptr_t, std::uintptr_t, const std::string&, py::array, py::array, py::array,
                    py::array_t<double, py::array::c_style | py::array::forcecast>,
                    py::array_t<double, py::array::c_style | py::array::forcecast>,
                    py::array_t<double, py::array::c_style | py::array::forcecast>,
                    py::array_t<double, py::array::c_style | py::array::forcecast>, int, int,
                    py::array_t<double, py::array::c_style | py::array::forcecast>, double, int>(),
           py::arg("model"), py::arg("data"), py::arg("lib"), py::arg("qpos"), py::arg("qvel"), py::arg("qfrc"),
           py::arg("Ku"), py::arg("KTdF"), py::arg("U"), py::arg("G"), py::arg("spring_q"), py::arg("spring_v"),
           py::arg("spring_f"), py::arg("spring_h"), py::arg("substeps"))
      .def("run", &Substeps::run, py::arg("reuse"))
      .def("apply", &Substeps::apply)
      .def("spring", &Substeps::spring, py::arg("x"))
      .def_property_readonly("reuses", &Substeps::reuses);
}
