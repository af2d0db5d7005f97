// Pinocchio's C++ on the same LWR4+ model as crates/model's benchmark, for
// tools/bench/model_vs_references.py (which writes the model file and builds this twice: against
// the `pin` wheel's shared library, and header-only with -march=native).
//
// Model file (text, whitespace-separated): gravity (3), n, then per joint: placement rotation
// (9, row-major) and translation (3), mass, com (3), inertia at com (9), body placement rotation
// (9) and translation (3); then the end-effector frame's rotation (9) and translation (3).
// Prints one line per call: "name median_ns".
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>


namespace pin = pinocchio;
using Ref = Eigen::Ref<const Eigen::VectorXd>;

static Eigen::Matrix3d read3(std::istream &in) {
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) in >> m(r, c);
  return m;
}

static Eigen::Vector3d readv(std::istream &in) {
  Eigen::Vector3d v;
  in >> v[0] >> v[1] >> v[2];
  return v;
}

template <class F>
static double median_ns(F &&f, int batches = 31, int per_batch = 2000) {
  std::vector<double> t;
  for (int i = 0; i < 200; ++i) f();  // warm-up
  for (int b = 0; b < batches; ++b) {
    auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < per_batch; ++i) f();
    auto t1 = std::chrono::steady_clock::now();
    t.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / per_batch);
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

int main(int argc, char **argv) {
  if (argc != 2) {
    std::cerr << "usage: pinocchio_bench MODEL_FILE\n";
    return 2;
  }
  std::ifstream in(argv[1]);
  if (!in) {
    std::cerr << "cannot read " << argv[1] << "\n";
    return 2;
  }
  pin::Model model;
  Eigen::Vector3d g = readv(in);
  model.gravity = pin::Motion(g, Eigen::Vector3d::Zero());
  int n = 0;
  in >> n;
  pin::JointIndex parent = 0;
  for (int i = 0; i < n; ++i) {
    Eigen::Matrix3d R = read3(in);
    Eigen::Vector3d p = readv(in);
    double m;
    in >> m;
    Eigen::Vector3d com = readv(in);
    Eigen::Matrix3d I = read3(in);
    Eigen::Matrix3d Rb = read3(in);
    Eigen::Vector3d pb = readv(in);
    parent = model.addJoint(parent, pin::JointModelRZ(), pin::SE3(R, p), "joint" + std::to_string(i + 1));
    model.appendBodyToJoint(parent, pin::Inertia(m, com, I), pin::SE3(Rb, pb));
  }
  Eigen::Matrix3d Re = read3(in);
  Eigen::Vector3d pe = readv(in);
  if (!in) {
    std::cerr << "malformed model file\n";
    return 2;
  }
  model.addFrame(pin::Frame("effector", parent, 0, pin::SE3(Re, pe), pin::OP_FRAME));
  const pin::FrameIndex ee = model.getFrameId("effector");
  pin::Data data(model);

  Eigen::VectorXd q(7), v(7), a(7);
  q << 0.1, -0.4, 0.3, -1.2, 0.5, 0.8, -0.2;
  v << 0.3, 0.1, -0.2, 0.4, -0.5, 0.2, 0.1;
  a << 1.0, -2.0, 0.5, 3.0, 0.1, -0.2, 0.05;
  const Ref qr(q), vr(v), ar(a);
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, 7), dJ(6, 7);
  Eigen::VectorXd out(7);

  auto report = [](const char *name, double ns) { std::printf("%s %.1f\n", name, ns); };

  report("pose_jacobian_and_derivative", median_ns([&] {
    pin::computeJointJacobiansTimeVariation(model, data, qr, vr);
    pin::updateFramePlacement(model, data, ee);
    J.setZero();
    dJ.setZero();
    pin::getFrameJacobian(model, data, ee, pin::LOCAL_WORLD_ALIGNED, J);
    pin::getFrameJacobianTimeVariation(model, data, ee, pin::LOCAL_WORLD_ALIGNED, dJ);
  }));
  report("mass_matrix", median_ns([&] { pin::crba(model, data, qr, pin::Convention::WORLD); }));
  report("gravity", median_ns([&] { pin::computeGeneralizedGravity(model, data, qr); }));
  report("coriolis_v", median_ns([&] {
    pin::computeCoriolisMatrix(model, data, qr, vr);
    out.noalias() = data.C * a;
  }));
  report("inverse_dynamics", median_ns([&] { pin::rnea(model, data, qr, vr, ar); }));
  report("forward_dynamics", median_ns([&] { pin::aba(model, data, qr, vr, ar, pin::Convention::WORLD); }));
  return 0;
}
