// feedrig plant: the linear mechanics along the feed axis in modal coordinates.
// This is the contract between the mechanics builders (rigid, built-in FE with
// Craig-Bampton, imported modal data) and the time-domain plant.
#pragma once

#include <Eigen/Dense>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace feedrig::sim {

// An error in a rig file or a modal data file. `key` is the dotted path of the
// offending entry ("mechanics.workbench.length_m"), empty when not about one key.
class RigError : public std::runtime_error {
 public:
  RigError(std::string key, const std::string& what)
      : std::runtime_error(key.empty() ? what : key + ": " + what), key_(std::move(key)) {}
  const std::string& key() const { return key_; }

 private:
  std::string key_;
};

// Mass-normalised modal model of the mechanics along X:
//   q'' + damping * q' + diag(omega_rad_s^2) * q = sum_p shapes[p] * f_p
// where f_p is a force along X applied at point p, and the X displacement of
// point p is shapes[p].dot(q). Mode 0 is the rigid-body translation
// (omega 0, shape 1/sqrt(total_mass_kg) at every point), kept exactly.
// Required points: "motor" (thrust and back-EMF), "encoder", "mirror",
// "payload" (external/cutting force), "guide" (where slide friction acts; for
// several sliders the mean of their X DOFs, so a force f at "guide" is shared
// equally among them).
struct ModalModel {
  Eigen::VectorXd omega_rad_s;        // n, ascending, omega_rad_s[0] == 0
  Eigen::MatrixXd damping;            // n x n, Phi^T C Phi [1/s]
  std::map<std::string, Eigen::VectorXd> shapes;  // point -> n-vector [m per unit q]
  double total_mass_kg = 0.0;         // mass of everything that moves along X
  // n, physical modal mass of each mode: the generalised mass when the mode is
  // scaled so that its largest X displacement over the five required points is 1,
  // i.e. 1 / max_p shapes[p][i]^2 (mode 0: total_mass_kg). See docs/mechanics.md.
  Eigen::VectorXd modal_mass_kg;
};

// Mechanics at the table's position (issue 16): the modal model rebuilt at
// positions x_m along the stroke (ascending, evenly spaced, >= 2; the table's
// rigid X displacement from the position the reference model is built at), all
// with the reference's modes in the same order and sign (matched by MAC on the
// table's coordinates), so that one modal state is valid at every position. The
// plant blends the two neighbouring positions' discrete systems linearly (see
// docs/mechanics.md "Along the stroke"). Empty: one position (every rig before).
struct StrokeSchedule {
  std::vector<double> x_m;
  std::vector<ModalModel> models;
  bool empty() const { return x_m.empty(); }
};

}  // namespace feedrig::sim
