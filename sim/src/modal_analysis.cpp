#include "feedrig/sim/modal_analysis.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/Eigenvalues>

namespace feedrig::sim {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

Eigen::MatrixXd damped_state_matrix(const ModalModel& m, const GuideLinearisation& g) {
  const Eigen::Index n = m.omega_rad_s.size();
  if (n == 0) throw std::invalid_argument("damped_state_matrix: no modes");
  Eigen::MatrixXd k = m.omega_rad_s.array().square().matrix().asDiagonal();
  Eigen::MatrixXd d = m.damping.size() ? m.damping : Eigen::MatrixXd::Zero(n, n);
  if (g.stiffness_n_per_m != 0.0 || g.damping_n_s_per_m != 0.0) {
    const auto it = m.shapes.find("guide");
    if (it == m.shapes.end()) throw std::invalid_argument("damped_state_matrix: no point \"guide\"");
    const Eigen::VectorXd& pg = it->second;
    k += g.stiffness_n_per_m * pg * pg.transpose();
    d += g.damping_n_s_per_m * pg * pg.transpose();
  }
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2 * n, 2 * n);
  a.topRightCorner(n, n).setIdentity();
  a.bottomLeftCorner(n, n) = -k;
  a.bottomRightCorner(n, n) = -d;
  return a;
}

const char* pole_kind_name(PoleKind k) {
  switch (k) {
    case PoleKind::kRigid: return "rigid";
    case PoleKind::kOscillatory: return "oscillatory";
    case PoleKind::kReal: return "real";
  }
  return "?";
}

std::vector<ComplexMode> complex_modes(const ModalModel& m, const GuideLinearisation& g) {
  const Eigen::MatrixXd a = damped_state_matrix(m, g);
  Eigen::EigenSolver<Eigen::MatrixXd> es(a, false);
  if (es.info() != Eigen::Success) throw std::runtime_error("complex_modes: eigensolver failed");
  const Eigen::VectorXcd lam = es.eigenvalues();
  double amax = 0.0;
  for (Eigen::Index i = 0; i < lam.size(); ++i) amax = std::max(amax, std::abs(lam[i]));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<ComplexMode> out;
  int zeros = 0;
  for (Eigen::Index i = 0; i < lam.size(); ++i) {
    const double re = lam[i].real(), im = lam[i].imag(), mag = std::abs(lam[i]);
    ComplexMode c{};
    if (mag <= 1e-6 * amax) {
      ++zeros;
      continue;
    } else if (std::abs(im) <= 1e-9 * mag) {
      c = {PoleKind::kReal, re, 0.0, 0.0, 0.0, nan, -1.0 / re, 1};
    } else {
      if (im < 0.0) continue;  // the conjugate of a pair listed once
      c = {PoleKind::kOscillatory, re, im, im / (2.0 * kPi), mag / (2.0 * kPi), -re / mag, nan, 1};
    }
    out.push_back(c);
  }
  if (zeros > 0) out.push_back({PoleKind::kRigid, 0.0, 0.0, 0.0, 0.0, nan, nan, zeros});
  std::stable_sort(out.begin(), out.end(), [](const ComplexMode& x, const ComplexMode& y) {
    const double ax = std::hypot(x.real_1_s, x.imag_rad_s), ay = std::hypot(y.real_1_s, y.imag_rad_s);
    return ax != ay ? ax < ay : x.imag_rad_s < y.imag_rad_s;
  });
  return out;
}

}  // namespace feedrig::sim
