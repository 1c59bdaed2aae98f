// Pinocchio's algorithms over many states in one call from Python.
//
// The closed loop (its environments: mmnn/simulation/simulator.py, the
// controller's model terms) and the window analysis (mmnn/model/_coupling.py)
// call Pinocchio once per environment or per row and step; from Python each
// call costs more in the binding than in the algorithm. The functions here make the same Pinocchio calls, in the same
// order, on the same model and data objects, for every row of their inputs:
// the algorithms themselves are the compiled ones of the installed Pinocchio
// library (its explicit template instantiations), so the numbers are the
// same as the Python calls' (tests/test_native.py holds them bit for bit).
//
// This file holds no physics of its own: no equation of the paper is here.

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <boost/python.hpp>

#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>

namespace bp = boost::python;

namespace {

using Model = pinocchio::Model;
using Data = pinocchio::Data;
using Rows = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
constexpr auto kWorld = pinocchio::LOCAL_WORLD_ALIGNED;

// A C-contiguous float64 array seen in place through the buffer protocol,
// as a (rows, cols) row-major matrix of its values (a state's (n,) vector
// is one row; (N, n, n) matrices are N rows of n * n): no copy, so what is
// written lands in the caller's array, and anything else (strided, another
// type, read-only where written, the wrong number of values) is refused.
class Array {
 public:
  Array(const bp::object & obj, const char * name, bool writable) : name_(name) {
    const int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj.ptr(), &view_, flags) != 0) {
      PyErr_Clear();
      throw std::invalid_argument(std::string(name) +
                                  " must be a C-contiguous float64 array" +
                                  (writable ? " that can be written" : ""));
    }
    held_ = true;
    const std::string format = view_.format ? view_.format : "B";
    if (view_.itemsize != 8 || (format != "d" && format != "<d" && format != "=d"))
      throw std::invalid_argument(std::string(name) + " must be a float64 array");
  }
  ~Array() { if (held_) PyBuffer_Release(&view_); }
  Array(const Array &) = delete;
  Array & operator=(const Array &) = delete;

  Eigen::Index size() const { return static_cast<Eigen::Index>(view_.len / 8); }

  // The number of rows of `cols` values each that the array holds.
  Eigen::Index rows_of(Eigen::Index cols) const {
    if (cols <= 0 || size() % cols != 0) {
      std::ostringstream out;
      out << name_ << " has " << size() << " values, not rows of " << cols;
      throw std::invalid_argument(out.str());
    }
    return size() / cols;
  }

  // Check the array holds rows x cols values; map() then sees it so.
  void expect(Eigen::Index rows, Eigen::Index cols) {
    if (size() != rows * cols) {
      std::ostringstream out;
      out << name_ << " has " << size() << " values, expected " << rows << " x "
          << cols;
      throw std::invalid_argument(out.str());
    }
    rows_ = rows;
    cols_ = cols;
  }

  Eigen::Map<Rows> map() { return {static_cast<double *>(view_.buf), rows_, cols_}; }

 private:
  Py_buffer view_{};
  bool held_ = false;
  const char * name_;
  Eigen::Index rows_ = 0, cols_ = 0;
};

void require(bool ok, const std::string & what) {
  if (!ok) throw std::invalid_argument(what);
}

// computeAllTerms as Pinocchio's Python binding makes it: the binding mirrors
// the upper triangle of M into the lower one (the algorithm fills the upper).
void compute_all_terms(const Model & model, Data & data, const Eigen::VectorXd & q,
                       const Eigen::VectorXd & v) {
  pinocchio::computeAllTerms(model, data, q, v);
  data.M.triangularView<Eigen::StrictlyLower>() =
      data.M.transpose().triangularView<Eigen::StrictlyLower>();
}

void require_frame(const Model & model, long frame) {
  require(frame >= 0 && frame < static_cast<long>(model.nframes),
          "frame id out of range");
}

// End-point position and world-aligned linear velocity at each (q, v):
// forwardKinematics(q, v), updateFramePlacement, getFrameVelocity, as
// MacroMiniModel.task_state_unchecked calls them. x, xd: (N, 3).
void task_states(const Model & model, Data & data, long frame, const bp::object & q_in,
                 const bp::object & v_in, const bp::object & x_out,
                 const bp::object & xd_out) {
  require_frame(model, frame);
  Array q_a(q_in, "q", false), v_a(v_in, "v", false);
  Array x_a(x_out, "x", true), xd_a(xd_out, "xd", true);
  const Eigen::Index n = q_a.rows_of(model.nq);
  q_a.expect(n, model.nq);
  v_a.expect(n, model.nv);
  x_a.expect(n, 3);
  xd_a.expect(n, 3);
  auto q = q_a.map(), v = v_a.map(), x = x_a.map(), xd = xd_a.map();
  const auto id = static_cast<pinocchio::FrameIndex>(frame);
  Eigen::VectorXd qi(model.nq), vi(model.nv);
  for (Eigen::Index i = 0; i < n; ++i) {
    qi = q.row(i).transpose();
    vi = v.row(i).transpose();
    pinocchio::forwardKinematics(model, data, qi, vi);
    const pinocchio::SE3 & placement = pinocchio::updateFramePlacement(model, data, id);
    const pinocchio::Motion velocity = pinocchio::getFrameVelocity(model, data, id, kWorld);
    x.row(i) = placement.translation().transpose();
    xd.row(i) = velocity.linear().transpose();
  }
}

// The mini's own terms of eq. (7) for each environment, each on its own
// model: computeAllTerms(q, [0, v_mini]) (as the binding makes it, v_mini
// the mini's part of the rows of v), the frame's classical acceleration
// and Jacobian, as MiniModel.evaluate_readings calls them; the mini block of
// M (upper triangle mirrored, in numpy's triu + triu(1).T arithmetic unless
// the model fills M whole), of nle, of J (first m rows) and of J-dot v.
// mass: (N, n * n), nle: (N, n), jac: (N, m * n), jdv: (N, m), n mini joints.
void mini_terms(const bp::list & models, const bp::list & datas, const bp::list & frames,
                long n_macro, long task_dim, const bp::list & full_mass,
                const bp::object & q_in, const bp::object & v_in,
                const bp::object & mass_out, const bp::object & nle_out,
                const bp::object & jac_out, const bp::object & jdv_out) {
  Array q_a(q_in, "q", false), v_a(v_in, "v", false);
  Array mass_a(mass_out, "mass", true), nle_a(nle_out, "nle", true);
  Array jac_a(jac_out, "jac", true), jdv_a(jdv_out, "jdv", true);
  const Eigen::Index n = bp::len(models);
  require(n > 0 && bp::len(datas) == n && bp::len(frames) == n &&
              bp::len(full_mass) == n,
          "one model, data, frame and mass flag per row");
  require(task_dim >= 1 && task_dim <= 3, "task_dim must be 1, 2 or 3");
  require(n_macro >= 0, "n_macro must not be negative");
  const long nm = n_macro, m = task_dim;
  const long nq = static_cast<long>(q_a.rows_of(1) / n);
  const long nv = static_cast<long>(v_a.rows_of(1) / n);
  const long nv_mini = nv - nm;
  require(nv_mini >= 1, "v must hold the macro's and the mini's joints");
  q_a.expect(n, nq);
  v_a.expect(n, nv);
  mass_a.expect(n, nv_mini * nv_mini);
  nle_a.expect(n, nv_mini);
  jac_a.expect(n, m * nv_mini);
  jdv_a.expect(n, m);
  auto q = q_a.map(), v = v_a.map(), mass = mass_a.map(), nle = nle_a.map();
  auto jac = jac_a.map(), jdv = jdv_a.map();
  Eigen::VectorXd qi, vi;
  pinocchio::Data::Matrix6x frame_jac;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Model & model = bp::extract<const Model &>(models[i]);
    Data & data = bp::extract<Data &>(datas[i]);
    const long frame = bp::extract<long>(frames[i]);
    const bool whole = bp::extract<bool>(full_mass[i]);
    require_frame(model, frame);
    require(model.nq == q.cols() && model.nv == nm + nv_mini,
            "a mini model's size does not match the rows");
    const auto id = static_cast<pinocchio::FrameIndex>(frame);
    qi = q.row(i).transpose();
    vi = Eigen::VectorXd::Zero(model.nv);  // the macro still
    vi.tail(nv_mini) = v.row(i).tail(nv_mini).transpose();
    compute_all_terms(model, data, qi, vi);
    const pinocchio::Motion acc =
        pinocchio::getFrameClassicalAcceleration(model, data, id, kWorld);
    frame_jac.setZero(6, model.nv);
    pinocchio::getFrameJacobian(model, data, id, kWorld, frame_jac);
    for (long r = 0; r < nv_mini; ++r) {
      for (long c = 0; c < nv_mini; ++c) {
        const double upper = data.M(nm + std::min(r, c), nm + std::max(r, c));
        double value;
        if (whole) value = data.M(nm + r, nm + c);
        else if (r <= c) value = upper + 0.0;  // triu(M) + triu(M, 1).T
        else value = 0.0 + upper;
        mass(i, r * nv_mini + c) = value;
      }
      nle(i, r) = data.nle(nm + r);
    }
    for (long r = 0; r < m; ++r) {
      for (long c = 0; c < nv_mini; ++c) jac(i, r * nv_mini + c) = frame_jac(r, nm + c);
      jdv(i, r) = acc.linear()(r);
    }
  }
}

// Pinocchio's part of the coupling residual at each row, in the order of
// mmnn.model._coupling._pinocchio_terms: nonLinearEffects(q, v_still),
// forwardKinematics(q, v_still, 0) and the classical acceleration, then
// computeAllTerms(q, v), the classical acceleration and the Jacobian; with
// parent >= 0 also that joint's world rotation (N, 9) and origin (N, 3).
void coupling_terms(const Model & model, Data & data, long frame, long parent,
                    const bp::object & q_in, const bp::object & v_in,
                    const bp::object & v_still_in, const bp::object & mass_out,
                    const bp::object & nle_out, const bp::object & nle_still_out,
                    const bp::object & jac_out, const bp::object & jdv_out,
                    const bp::object & jdv_still_out, const bp::object & rotation_out,
                    const bp::object & origin_out) {
  require_frame(model, frame);
  require(parent < static_cast<long>(model.njoints), "joint id out of range");
  Array q_a(q_in, "q", false), v_a(v_in, "v", false), s_a(v_still_in, "v_still", false);
  Array mass_a(mass_out, "mass", true), nle_a(nle_out, "nle", true);
  Array nles_a(nle_still_out, "nle_still", true), jac_a(jac_out, "jac", true);
  Array jdv_a(jdv_out, "jdv", true), jdvs_a(jdv_still_out, "jdv_still", true);
  Array rot_a(rotation_out, "rotation", true), org_a(origin_out, "origin", true);
  const Eigen::Index n = q_a.rows_of(model.nq);
  const long nv = model.nv;
  q_a.expect(n, model.nq);
  v_a.expect(n, nv);
  s_a.expect(n, nv);
  mass_a.expect(n, nv * nv);
  nle_a.expect(n, nv);
  nles_a.expect(n, nv);
  jac_a.expect(n, 6 * nv);
  jdv_a.expect(n, 3);
  jdvs_a.expect(n, 3);
  if (parent >= 0) {
    rot_a.expect(n, 9);
    org_a.expect(n, 3);
  }
  auto q = q_a.map(), v = v_a.map(), v_still = s_a.map();
  auto mass = mass_a.map(), nle = nle_a.map(), nle_still = nles_a.map();
  auto jac = jac_a.map(), jdv = jdv_a.map(), jdv_still = jdvs_a.map();
  auto rotation = rot_a.map(), origin = org_a.map();
  const auto id = static_cast<pinocchio::FrameIndex>(frame);
  Eigen::VectorXd qi(model.nq), vi(nv), si(nv), zeros = Eigen::VectorXd::Zero(nv);
  pinocchio::Data::Matrix6x frame_jac;
  for (Eigen::Index i = 0; i < n; ++i) {
    qi = q.row(i).transpose();
    vi = v.row(i).transpose();
    si = v_still.row(i).transpose();
    nle_still.row(i) = pinocchio::nonLinearEffects(model, data, qi, si).transpose();
    pinocchio::forwardKinematics(model, data, qi, si, zeros);
    jdv_still.row(i) =
        pinocchio::getFrameClassicalAcceleration(model, data, id, kWorld).linear().transpose();
    compute_all_terms(model, data, qi, vi);
    jdv.row(i) =
        pinocchio::getFrameClassicalAcceleration(model, data, id, kWorld).linear().transpose();
    frame_jac.setZero(6, nv);
    pinocchio::getFrameJacobian(model, data, id, kWorld, frame_jac);
    for (long r = 0; r < nv; ++r)
      for (long c = 0; c < nv; ++c) mass(i, r * nv + c) = data.M(r, c);
    nle.row(i) = data.nle.transpose();
    for (long r = 0; r < 6; ++r)
      for (long c = 0; c < nv; ++c) jac(i, r * nv + c) = frame_jac(r, c);
    if (parent >= 0) {
      const pinocchio::SE3 & carrier = data.oMi[static_cast<std::size_t>(parent)];
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) rotation(i, 3 * r + c) = carrier.rotation()(r, c);
        origin(i, r) = carrier.translation()(r);
      }
    }
  }
}

// Forward dynamics at each row: aba(q, v, tau) in the WORLD convention, as
// MacroMiniModel.batch_forward_dynamics_function calls it from Python, through
// the library's instantiation for Eigen::Ref arguments (the binding's).
// q: (N, nq), v, tau, out: (N, nv).
void aba_rows(const Model & model, Data & data, const bp::object & q_in,
              const bp::object & v_in, const bp::object & tau_in,
              const bp::object & out) {
  using Vector = Eigen::VectorXd;
  using Ref = Eigen::Ref<const Vector>;
  Array q_a(q_in, "q", false), v_a(v_in, "v", false), t_a(tau_in, "tau", false);
  Array out_a(out, "out", true);
  const Eigen::Index n = q_a.rows_of(model.nq);
  q_a.expect(n, model.nq);
  v_a.expect(n, model.nv);
  t_a.expect(n, model.nv);
  out_a.expect(n, model.nv);
  auto q = q_a.map(), v = v_a.map(), tau = t_a.map(), ddq = out_a.map();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Map<const Vector> qi(q.row(i).data(), model.nq);
    const Eigen::Map<const Vector> vi(v.row(i).data(), model.nv);
    const Eigen::Map<const Vector> ti(tau.row(i).data(), model.nv);
    ddq.row(i) = pinocchio::aba<double, 0, pinocchio::JointCollectionDefaultTpl, Ref, Ref, Ref>(
                     model, data, Ref(qi), Ref(vi), Ref(ti), pinocchio::Convention::WORLD)
                     .transpose();
  }
}

// M, the nonlinear effects, the task Jacobian and J-dot v at each row, as
// MacroMiniModel.dynamics_rows calls them from Python: computeAllTerms(q, v),
// M's upper triangle mirrored in numpy's triu(M) + triu(M, 1).T arithmetic,
// the frame's Jacobian (first m rows) and classical acceleration.
// mass: (N, nv * nv), nle: (N, nv), jac: (N, m * nv), jdv: (N, m).
void dynamics_rows(const Model & model, Data & data, long frame, long task_dim,
                   const bp::object & q_in, const bp::object & v_in,
                   const bp::object & mass_out, const bp::object & nle_out,
                   const bp::object & jac_out, const bp::object & jdv_out) {
  require_frame(model, frame);
  require(task_dim >= 1 && task_dim <= 3, "task_dim must be 1, 2 or 3");
  Array q_a(q_in, "q", false), v_a(v_in, "v", false);
  Array mass_a(mass_out, "mass", true), nle_a(nle_out, "nle", true);
  Array jac_a(jac_out, "jac", true), jdv_a(jdv_out, "jdv", true);
  const Eigen::Index n = q_a.rows_of(model.nq);
  const long nv = model.nv, m = task_dim;
  q_a.expect(n, model.nq);
  v_a.expect(n, nv);
  mass_a.expect(n, nv * nv);
  nle_a.expect(n, nv);
  jac_a.expect(n, m * nv);
  jdv_a.expect(n, m);
  auto q = q_a.map(), v = v_a.map(), mass = mass_a.map(), nle = nle_a.map();
  auto jac = jac_a.map(), jdv = jdv_a.map();
  const auto id = static_cast<pinocchio::FrameIndex>(frame);
  Eigen::VectorXd qi(model.nq), vi(nv);
  pinocchio::Data::Matrix6x frame_jac;
  for (Eigen::Index i = 0; i < n; ++i) {
    qi = q.row(i).transpose();
    vi = v.row(i).transpose();
    pinocchio::computeAllTerms(model, data, qi, vi);
    for (long r = 0; r < nv; ++r) {
      for (long c = 0; c < nv; ++c) {
        const double upper = data.M(std::min(r, c), std::max(r, c));
        mass(i, r * nv + c) = r <= c ? upper + 0.0 : 0.0 + upper;
      }
    }
    nle.row(i) = data.nle.transpose();
    frame_jac.setZero(6, nv);
    pinocchio::getFrameJacobian(model, data, id, kWorld, frame_jac);
    for (long r = 0; r < m; ++r)
      for (long c = 0; c < nv; ++c) jac(i, r * nv + c) = frame_jac(r, c);
    const pinocchio::Motion acc =
        pinocchio::getFrameClassicalAcceleration(model, data, id, kWorld);
    for (long r = 0; r < m; ++r) jdv(i, r) = acc.linear()(r);
  }
}

}  // namespace

BOOST_PYTHON_MODULE(_pinocchio_rows) {
  bp::scope().attr("PINOCCHIO_VERSION") = std::string(PINOCCHIO_VERSION);
  bp::def("task_states", &task_states,
          bp::args("model", "data", "frame", "q", "v", "x", "xd"));
  bp::def("aba_rows", &aba_rows, bp::args("model", "data", "q", "v", "tau", "out"));
  bp::def("dynamics_rows", &dynamics_rows,
          bp::args("model", "data", "frame", "task_dim", "q", "v", "mass", "nle", "jac",
                   "jdv"));
  bp::def("mini_terms", &mini_terms,
          bp::args("models", "datas", "frames", "n_macro", "task_dim", "full_mass",
                   "q", "v", "mass", "nle", "jac", "jdv"));
  bp::def("coupling_terms", &coupling_terms,
          bp::args("model", "data", "frame", "parent", "q", "v", "v_still", "mass",
                   "nle", "nle_still", "jac", "jdv", "jdv_still", "rotation", "origin"));
}
