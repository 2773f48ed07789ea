// Pinocchio's side of armloop's speed comparison (scripts/pinocchio-bench.sh builds and runs it).
//
// The same work as armloop's criterion benches (benches/step.rs), on the same inputs: the first
// 500 ticks of the same closed-loop run, read from `armloop sim`'s log.csv (t, q…, qd…, qdd…).
//
//   bench <urdf> <base-unused> <tip-frame> <log.csv> <task-dim> [lock-joint …]
//
// prints one line per benchmark, "name ns", the median of 31 batches of ~20 ms each.
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/parsers/urdf.hpp>
#include <pinocchio/spatial.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

using namespace pinocchio;
using Clock = std::chrono::steady_clock;

struct Row {
  Eigen::VectorXd q, v, a;
};

static std::vector<Row> read_log(const std::string &path, int nv, std::size_t rows) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // header
  std::vector<Row> out;
  while (out.size() < rows && std::getline(in, line)) {
    std::stringstream ss(line);
    std::string cell;
    std::vector<double> x;
    while (std::getline(ss, cell, ',')) x.push_back(std::atof(cell.c_str()));
    if ((int)x.size() < 1 + 3 * nv) break;
    Row r{Eigen::VectorXd(nv), Eigen::VectorXd(nv), Eigen::VectorXd(nv)};
    for (int i = 0; i < nv; ++i) {
      r.q[i] = x[1 + i];
      r.v[i] = x[1 + nv + i];
      r.a[i] = x[1 + 2 * nv + i];
    }
    out.push_back(r);
  }
  return out;
}

// Median ns per call of f(i) over 31 batches, after a warm-up; i cycles over the inputs.
template <typename F>
static double median_ns(F &&f, std::size_t n) {
  std::size_t i = 0, iters = 1;
  // Warm up and size a batch to ~20 ms.
  for (;;) {
    auto t0 = Clock::now();
    for (std::size_t k = 0; k < iters; ++k) f(i++ % n);
    double s = std::chrono::duration<double>(Clock::now() - t0).count();
    if (s > 0.02) break;
    iters *= 2;
  }
  std::vector<double> ns;
  for (int b = 0; b < 31; ++b) {
    auto t0 = Clock::now();
    for (std::size_t k = 0; k < iters; ++k) f(i++ % n);
    ns.push_back(std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / iters);
  }
  std::nth_element(ns.begin(), ns.begin() + 15, ns.end());
  return ns[15];
}

static volatile double sink;

int main(int argc, char **argv) {
  if (argc < 6) {
    std::fprintf(stderr, "usage: bench <urdf> <base> <tip-frame> <log.csv> <task-dim> [lock…]\n");
    return 2;
  }
  Model full;
  pinocchio::urdf::buildModel(argv[1], full);
  std::vector<JointIndex> lock;
  for (int k = 6; k < argc; ++k) lock.push_back(full.getJointId(argv[k]));
  Model model = lock.empty() ? full : buildReducedModel(full, lock, neutral(full));
  Data data(model);
  const int nv = model.nv, dim = std::atoi(argv[5]);
  const FrameIndex tip = model.getFrameId(argv[3]);
  if (tip >= model.frames.size()) {
    std::fprintf(stderr, "no frame %s\n", argv[3]);
    return 2;
  }
  auto in = read_log(argv[4], nv, 500);
  if (in.size() < 10) {
    std::fprintf(stderr, "%s: too few rows for %d joints\n", argv[4], nv);
    return 2;
  }
  const std::size_t n = in.size();
  Data::Matrix6x J(6, nv);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(nv);

  std::printf("rnea %.1f\n", median_ns([&](std::size_t i) {
    rnea(model, data, in[i].q, in[i].v, in[i].a);
    sink = data.tau[0];
  }, n));
  std::printf("h %.1f\n", median_ns([&](std::size_t i) {
    nonLinearEffects(model, data, in[i].q, in[i].v);
    sink = data.nle[0];
  }, n));
  // CRBA in both of Pinocchio's conventions; the faster one is compared.
  double local = median_ns([&](std::size_t i) {
    crba(model, data, in[i].q, Convention::LOCAL);
    sink = data.M(0, 0);
  }, n);
  double world = median_ns([&](std::size_t i) {
    crba(model, data, in[i].q, Convention::WORLD);
    sink = data.M(0, 0);
  }, n);
  std::printf("crba %.1f\ncrba_local %.1f\ncrba_world %.1f\n", std::min(local, world), local, world);
  // FK + J + J̇q̇ at the tip, in the base-aligned frame at the tip (armloop's task frame).
  std::printf("kinematics %.1f\n", median_ns([&](std::size_t i) {
    forwardKinematics(model, data, in[i].q, in[i].v, zero);
    computeJointJacobians(model, data);
    updateFramePlacement(model, data, tip);
    J.setZero();
    getFrameJacobian(model, data, tip, LOCAL_WORLD_ALIGNED, J);
    Motion a = getFrameClassicalAcceleration(model, data, tip, LOCAL_WORLD_ALIGNED);
    sink = J(0, 0) + a.linear()[0];
  }, n));
  // The task-space step: M, h, J, J̇q̇, the pose (or position) error, and the damped least
  // squares of armloop's paper law, τ = M [λ J⁺ r + q̈ + (I − J⁺J)(z − q̈)] + h, with
  // J⁺ = Jᵀ (J Jᵀ + μ² I)⁻¹ by a Cholesky factor, and the null-space term only when N > D.
  const SE3 target = [&] {
    forwardKinematics(model, data, in[0].q);
    return updateFramePlacement(model, data, tip);
  }();
  // Every temporary is allocated here, once, as armloop's step allocates nothing.
  Eigen::MatrixXd Jt(dim, nv), G(dim, dim);
  Eigen::VectorXd r(dim), w(dim), y(nv), z(nv), tau(nv);
  Eigen::LLT<Eigen::MatrixXd> llt(dim);
  // Two ways to get the terms: one call per term (crba, nonLinearEffects, forwardKinematics
  // with q̈ = 0, computeJointJacobians), or computeAllTerms, one pass that also makes the
  // centre of mass and energies; the faster of the two is compared.
  auto task = [&](const Row &m) {
    const SE3 &x = updateFramePlacement(model, data, tip);
    data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
    J.setZero();
    getFrameJacobian(model, data, tip, LOCAL_WORLD_ALIGNED, J);
    Motion jdqd = getFrameClassicalAcceleration(model, data, tip, LOCAL_WORLD_ALIGNED);
    Motion xd = getFrameVelocity(model, data, tip, LOCAL_WORLD_ALIGNED);
    Eigen::Matrix<double, 6, 1> e, ed, bias;
    e.head<3>() = target.translation() - x.translation();
    e.tail<3>() = x.rotation() * log3(x.rotation().transpose() * target.rotation());
    ed.head<3>() = -xd.linear();
    ed.tail<3>() = -xd.angular();
    bias.head<3>() = jdqd.linear();
    bias.tail<3>() = jdqd.angular();
    Jt = J.topRows(dim) * 0.5;
    r = 100.0 * e.head(dim) + 20.0 * ed.head(dim) - bias.head(dim);
    G.noalias() = Jt * Jt.transpose();
    G.diagonal().array() += 1e-6;
    llt.compute(G);
    w = llt.solve(r);
    y.noalias() = Jt.transpose() * w;
    if (nv > dim) {
      z = -25.0 * m.q - 10.0 * m.v - m.a;
      w.noalias() = Jt * z;
      llt.solveInPlace(w);
      z.noalias() -= Jt.transpose() * w;
      y = 0.1 * y + m.a + z;
    } else {
      y = 0.1 * y + m.a;
    }
    tau = data.nle;
    tau.noalias() += data.M * y;
    sink = tau[0];
  };
  double separate = median_ns([&](std::size_t i) {
    const Row &m = in[i];
    crba(model, data, m.q, Convention::LOCAL);
    nonLinearEffects(model, data, m.q, m.v);
    forwardKinematics(model, data, m.q, m.v, zero);
    computeJointJacobians(model, data);
    task(m);
  }, n);
  double all = median_ns([&](std::size_t i) {
    const Row &m = in[i];
    computeAllTerms(model, data, m.q, m.v);
    task(m);
  }, n);
  std::printf("step %.1f\nstep_separate %.1f\nstep_all_terms %.1f\n", std::min(separate, all), separate, all);
  return 0;
}
