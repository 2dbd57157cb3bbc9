// Pinocchio baseline for `brace bench`: the same robot, the same 16 states and the same timing
// method as cli/src/bench.rs, so the two can be run one after the other and compared as ratios.
//
// Usage:
//   timings URDF --dump-states FILE      write the 16 states as JSON for `brace inspect --states`
//   timings URDF --print-state K         print state K as three lines: q, qd, qdd (comma-separated)
//   timings URDF [--check FILE] [--batches N]
//       FILE holds brace's results, one line each: "K rnea v..." / "K jacobian v..." /
//       "K mass_matrix v..." (matrices row-major). Each line is compared with Pinocchio
//       (max |difference| <= 1e-9); the verdicts go to stderr, and a failed check exits 1.
//       Then the kernels are timed and one JSON object is printed on stdout.
//
// Timing method (as bench.rs): 50 ms warm-up to estimate the cost of a call, batches sized to
// about 2 ms (10 to 1e6 calls), median over N batches (default 41) of batch time / batch size.
// Call i uses state i % 16.

#include <pinocchio/parsers/urdf.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/crba.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;

// Keeps the compiler from dropping or hoisting work: the pointed-to memory may be read or
// written here, as far as the optimiser knows.
inline void opaque(const void* p) { asm volatile("" : : "g"(p) : "memory"); }

struct State {
  Eigen::VectorXd q, qd, qdd;
};

// Stops the compiler from fusing a multiply and an add into one FMA (as -march=native allows),
// so the states are bit for bit those Rust computes.
inline double unfused(double x) {
  asm volatile("" : "+x"(x));
  return x;
}

// The states of cli/src/bench.rs, with the joint limits Pinocchio read from the same URDF.
std::vector<State> make_states(const pinocchio::Model& model) {
  const int n = model.nv;
  std::vector<State> states;
  for (int s = 0; s < 16; ++s) {
    State st{Eigen::VectorXd(n), Eigen::VectorXd(n), Eigen::VectorXd(n)};
    for (int i = 0; i < n; ++i) {
      const double lo = std::max(model.lowerPositionLimit[i], -3.0);
      const double hi = std::min(model.upperPositionLimit[i], 3.0);
      st.q[i] = lo + unfused((hi - lo) * unfused(0.5 + unfused(0.4 * std::sin(double(s * 7 + i * 3)))));
      st.qd[i] = std::cos(double(s + 2 * i));
      st.qdd[i] = std::sin(double(3 * s + i));
    }
    states.push_back(st);
  }
  return states;
}

template <class F>
double time_per_call(int batches, F&& f) {
  const auto warm = Clock::now();
  size_t calls = 0;
  while (Clock::now() - warm < std::chrono::milliseconds(50)) {
    f(calls);
    ++calls;
  }
  const double per_call = std::chrono::duration<double>(Clock::now() - warm).count() / double(calls);
  const size_t batch = std::clamp<size_t>(size_t(2e-3 / per_call), 10, 1000000);
  std::vector<double> samples;
  for (int b = 0; b < std::max(batches, 1); ++b) {
    const auto start = Clock::now();
    for (size_t i = 0; i < batch; ++i) f(i);
    samples.push_back(std::chrono::duration<double, std::nano>(Clock::now() - start).count() / double(batch));
  }
  std::sort(samples.begin(), samples.end());
  return samples[samples.size() / 2];
}

std::string join(const Eigen::VectorXd& v) {
  std::string out;
  char buf[40];
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%s%.17g", i ? "," : "", v[i]);
    out += buf;
  }
  return out;
}

// Pinocchio's results for one state, laid out as brace's `inspect --json` prints them.
std::vector<double> pinocchio_values(const pinocchio::Model& model, pinocchio::Data& data,
                                     pinocchio::FrameIndex tip, const State& s, const std::string& what) {
  std::vector<double> out;
  if (what == "rnea") {
    const Eigen::VectorXd& tau = pinocchio::rnea(model, data, s.q, s.qd, s.qdd);
    out.assign(tau.data(), tau.data() + tau.size());
  } else if (what == "jacobian") {
    pinocchio::Data::Matrix6x J = pinocchio::Data::Matrix6x::Zero(6, model.nv);
    pinocchio::computeFrameJacobian(model, data, s.q, tip, pinocchio::LOCAL_WORLD_ALIGNED, J);
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < model.nv; ++c) out.push_back(J(r, c));
  } else if (what == "mass_matrix") {
    pinocchio::crba(model, data, s.q);
    Eigen::MatrixXd M = data.M.selfadjointView<Eigen::Upper>();
    for (int r = 0; r < model.nv; ++r)
      for (int c = 0; c < model.nv; ++c) out.push_back(M(r, c));
  }
  return out;
}

// Compares every line of FILE with Pinocchio; returns false if any differs by more than 1e-9.
bool check(const pinocchio::Model& model, pinocchio::Data& data, pinocchio::FrameIndex tip,
           const std::vector<State>& states, const std::string& path) {
  std::ifstream in(path);
  if (!in) {
    std::fprintf(stderr, "cannot read %s\n", path.c_str());
    return false;
  }
  bool all_ok = true, shown = false;
  int lines = 0;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream words(line);
    int k;
    std::string what;
    if (!(words >> k >> what)) continue;
    std::vector<double> brace;
    for (double v; words >> v;) brace.push_back(v);
    if (k < 0 || k >= int(states.size())) {
      std::fprintf(stderr, "check: state %d out of range\n", k);
      return false;
    }
    const std::vector<double> pin = pinocchio_values(model, data, tip, states[k], what);
    double worst = 0.0;
    const bool sized = !pin.empty() && pin.size() == brace.size();
    for (size_t i = 0; sized && i < pin.size(); ++i) worst = std::max(worst, std::abs(pin[i] - brace[i]));
    const bool ok = sized && worst <= 1e-9;
    all_ok = all_ok && ok;
    ++lines;
    if (what == "rnea" || !ok) {
      std::fprintf(stderr, "check state %2d %-11s %zu values, max |pinocchio - brace| = %.3e  %s\n", k,
                   what.c_str(), brace.size(), worst, ok ? "OK (<= 1e-9)" : "FAIL");
      if (what == "rnea" && !shown) {  // the vectors of the first state, for the eye
        shown = true;
        std::string p, b;
        for (size_t i = 0; i < pin.size(); ++i) {
          char buf[32];
          std::snprintf(buf, sizeof buf, " %.12f", pin[i]);
          p += buf;
        }
        for (size_t i = 0; i < brace.size(); ++i) {
          char buf[32];
          std::snprintf(buf, sizeof buf, " %.12f", brace[i]);
          b += buf;
        }
        std::fprintf(stderr, "    pinocchio rnea:%s\n    brace     rnea:%s\n", p.c_str(), b.c_str());
      }
    }
  }
  std::fprintf(stderr, "check: %d comparisons, %s\n", lines, (all_ok && lines > 0) ? "all OK" : "FAILED");
  return all_ok && lines > 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s URDF [--dump-states FILE | --print-state K | --check FILE] [--batches N]\n", argv[0]);
    return 2;
  }
  std::string urdf = argv[1], dump, check_file;
  int print_state = -1, batches = 41;
  for (int a = 2; a + 1 < argc; a += 2) {
    const std::string flag = argv[a], value = argv[a + 1];
    if (flag == "--dump-states") dump = value;
    else if (flag == "--print-state") print_state = std::atoi(value.c_str());
    else if (flag == "--check") check_file = value;
    else if (flag == "--batches") batches = std::atoi(value.c_str());
    else {
      std::fprintf(stderr, "unknown option %s\n", flag.c_str());
      return 2;
    }
  }

  pinocchio::Model model;
  pinocchio::urdf::buildModel(urdf, model);  // fixed base: the URDF root is the world
  pinocchio::Data data(model);
  const pinocchio::FrameIndex tip = model.getFrameId("right_hand", pinocchio::BODY);
  if (tip >= model.frames.size()) {
    std::fprintf(stderr, "no frame right_hand in %s\n", urdf.c_str());
    return 1;
  }
  const std::vector<State> states = make_states(model);

  if (!dump.empty()) {
    std::ofstream out(dump);
    out << "[\n";
    for (size_t s = 0; s < states.size(); ++s)
      out << "  {\"q\": [" << join(states[s].q) << "], \"qd\": [" << join(states[s].qd) << "], \"qdd\": ["
          << join(states[s].qdd) << "]}" << (s + 1 < states.size() ? "," : "") << "\n";
    out << "]\n";
    return 0;
  }
  if (print_state >= 0) {
    const State& s = states.at(size_t(print_state));
    std::printf("%s\n%s\n%s\n", join(s.q).c_str(), join(s.qd).c_str(), join(s.qdd).c_str());
    return 0;
  }

  std::string names;
  for (pinocchio::JointIndex j = 1; j < pinocchio::JointIndex(model.njoints); ++j)
    names += (j > 1 ? "," : "") + model.names[j];
  std::fprintf(stderr, "pinocchio %s: model '%s', nq %d, nv %d, joints %s, tip frame right_hand (parent joint %s)\n",
               PINOCCHIO_VERSION, model.name.c_str(), model.nq, model.nv, names.c_str(),
               model.names[model.frames[tip].parentJoint].c_str());
  if (!check_file.empty() && !check(model, data, tip, states, check_file)) return 1;

  const size_t count = states.size();
  auto pick = [&](size_t i) -> const State& { return states[i % count]; };
  pinocchio::Data::Matrix6x J = pinocchio::Data::Matrix6x::Zero(6, model.nv);

  const double empty_ns = time_per_call(batches, [&](size_t i) {
    opaque(&i);
    opaque(&pick(i));
  });
  // (a) Forward kinematics of the tip's supporting joints (all 7 here) plus the 6x7 tip Jacobian
  // in LOCAL_WORLD_ALIGNED (base axes, tip origin): one computeFrameJacobian call.
  const double fk_jacobian_ns = time_per_call(batches, [&](size_t i) {
    const State& s = pick(i);
    opaque(&s);
    J.setZero();
    pinocchio::computeFrameJacobian(model, data, s.q, tip, pinocchio::LOCAL_WORLD_ALIGNED, J);
    opaque(J.data());
  });
  // (a') The same result in separate steps: forwardKinematics, joint Jacobians from the computed
  // placements, the tip frame's placement, then getFrameJacobian.
  const double fk_jacobian_split_ns = time_per_call(batches, [&](size_t i) {
    const State& s = pick(i);
    opaque(&s);
    pinocchio::forwardKinematics(model, data, s.q);
    pinocchio::computeJointJacobians(model, data);
    pinocchio::updateFramePlacement(model, data, tip);
    J.setZero();
    pinocchio::getFrameJacobian(model, data, tip, pinocchio::LOCAL_WORLD_ALIGNED, J);
    opaque(J.data());
  });
  // (b) Inverse dynamics.
  const double rnea_ns = time_per_call(batches, [&](size_t i) {
    const State& s = pick(i);
    opaque(&s);
    pinocchio::rnea(model, data, s.q, s.qd, s.qdd);
    opaque(data.tau.data());
  });
  // (c) Mass matrix. crba fills only the upper triangle; brace returns the full symmetric
  // matrix, so the lower triangle is filled from the upper one inside the timed call.
  const double crba_ns = time_per_call(batches, [&](size_t i) {
    const State& s = pick(i);
    opaque(&s);
    pinocchio::crba(model, data, s.q);
    data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
    opaque(data.M.data());
  });
  const double crba_upper_ns = time_per_call(batches, [&](size_t i) {
    const State& s = pick(i);
    opaque(&s);
    pinocchio::crba(model, data, s.q);
    opaque(data.M.data());
  });
  // (d) Forward kinematics plus the world-frame Jacobians of all joints (data.J).
  const double all_joint_jacobians_ns = time_per_call(batches, [&](size_t i) {
    const State& s = pick(i);
    opaque(&s);
    pinocchio::computeJointJacobians(model, data, s.q);
    opaque(data.J.data());
  });

  auto r = [](double v) { return std::round(v * 10.0) / 10.0; };
  std::printf(
      "{\"pinocchio_fk_jacobian_ns\":%.1f,\"pinocchio_rnea_ns\":%.1f,\"pinocchio_crba_ns\":%.1f,"
      "\"pinocchio_all_joint_jacobians_ns\":%.1f,\"pinocchio_fk_jacobian_split_ns\":%.1f,"
      "\"pinocchio_crba_upper_only_ns\":%.1f,\"pinocchio_empty_ns\":%.1f}\n",
      r(fk_jacobian_ns), r(rnea_ns), r(crba_ns), r(all_joint_jacobians_ns), r(fk_jacobian_split_ns),
      r(crba_upper_ns), r(empty_ns));
  return 0;
}
