// feedrig._native: the Python binding of the linked rig. Refusals come back as
// values (None, or a dict with code/param/reason) so that the Python layer
// raises the same typed errors for every link.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/complex.h>
#include <pybind11/stl.h>

#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "drive_service.hpp"
#include "feedrig/sim/joint_id.hpp"
#include "feedrig/sim/mechanics.hpp"
#include "feedrig/sim/modal_analysis.hpp"
#include "feedrig/sim/modal_io.hpp"
#include "feedrig/sim/rig.hpp"
#include "linked_rig.hpp"
#include "param_store.hpp"

namespace py = pybind11;
using feedrig::LinkedRig;

namespace feedrig::batch {
void register_batch(py::module_& m);  // batch.cpp: the tuner's batch evaluation path
}
using feedrig::port::Refusal;

namespace {

py::object refusal(const Refusal& r) {
  if (r.ok()) return py::none();
  py::dict d;
  d["code"] = r.code;
  d["param"] = r.param;
  d["reason"] = r.reason;
  return std::move(d);
}

py::object code_result(int32_t rc, const char* what) { return refusal(feedrig::port::code_refusal(rc, what)); }

// A test move from the host's names ("step", "sine", "trapezoid", "excite", "scurve"); nullopt for another kind.
std::optional<fr_move_t> make_move(const std::string& kind, double amplitude_m, double duration_s,
                                   double frequency_hz, double v_max_m_s, double a_max_m_s2,
                                   double j_max_m_s3) {
  fr_move_t mv{};
  if (kind == "step") mv.kind = FR_MOVE_STEP;
  else if (kind == "sine") mv.kind = FR_MOVE_SINE;
  else if (kind == "trapezoid") mv.kind = FR_MOVE_TRAPEZOID;
  else if (kind == "excite") mv.kind = FR_MOVE_EXCITE;
  else if (kind == "scurve") mv.kind = FR_MOVE_SCURVE;
  else return std::nullopt;
  mv.amplitude_m = amplitude_m;
  mv.duration_s = duration_s;
  mv.frequency_hz = frequency_hz;
  mv.v_max_m_s = v_max_m_s;
  mv.a_max_m_s2 = a_max_m_s2;
  mv.j_max_m_s3 = j_max_m_s3;
  return mv;
}

py::dict rig_info(const feedrig::sim::Rig& rig) {
  py::dict d;
  d["name"] = rig.name;
  d["description"] = rig.description;
  d["version"] = rig.version;
  d["path"] = rig.path;
  d["tick_hz"] = rig.tick_hz;
  d["payload_kg"] = rig.payload_kg;
  const char* kinds[] = {"rigid", "flexible", "modal_file"};
  d["mechanics"] = kinds[static_cast<int>(rig.mechanics_kind)];
  py::list drive;
  for (const auto& [k, v] : rig.drive) drive.append(py::make_tuple(k, v));
  d["drive"] = drive;
  return d;
}

py::list mode_list(const feedrig::sim::ModalModel& m) {
  py::list out;
  for (const auto& mi : feedrig::sim::mode_table(m)) {
    py::dict d;
    d["frequency_hz"] = mi.freq_hz;
    d["damping_ratio"] = mi.damping_ratio;
    d["modal_mass_kg"] = mi.modal_mass_kg;
    d["participation_encoder"] = mi.participation_encoder;
    d["participation_mirror"] = mi.participation_mirror;
    out.append(d);
  }
  return out;
}

feedrig::sim::Rig load(const std::string& path, std::optional<double> payload_kg) {
  feedrig::sim::Rig rig = feedrig::sim::load_rig(path);
  if (payload_kg) rig = rig.with_payload(*payload_kg);
  return rig;
}

// The linear terms at the guide point for a linearisation of the rig's guide
// friction: "sliding" (gross sliding: the viscous part only; Coulomb/LuGre
// contribute no slope), "pre-rolling" (LuGre only: + sigma0 and sigma1).
feedrig::sim::GuideLinearisation guide_linearisation(const feedrig::sim::Rig& rig, const std::string& which) {
  feedrig::sim::GuideLinearisation g;
  g.damping_n_s_per_m = rig.friction.viscous_n_s_per_m;
  if (which == "pre-rolling") {
    if (rig.friction.model != feedrig::sim::FrictionModel::kLuGre) {
      throw feedrig::sim::RigError("friction.model", "a pre-rolling linearisation needs friction.model = \"lugre\"");
    }
    g.stiffness_n_per_m = rig.friction.stiffness_n_per_m;
    g.damping_n_s_per_m += rig.friction.damping_n_s_per_m;
  } else if (which != "sliding") {
    throw std::invalid_argument("linearisation must be \"sliding\" or \"pre-rolling\"");
  }
  return g;
}

py::list complex_mode_list(const feedrig::sim::ModalModel& m, const feedrig::sim::GuideLinearisation& g) {
  py::list out;
  for (const auto& c : feedrig::sim::complex_modes(m, g)) {
    py::dict d;
    d["kind"] = feedrig::sim::pole_kind_name(c.kind);
    d["real_1_s"] = c.real_1_s;
    d["imag_rad_s"] = c.imag_rad_s;
    d["damped_frequency_hz"] = c.damped_hz;
    d["natural_frequency_hz"] = c.natural_hz;
    d["damping_ratio"] = c.damping_ratio;
    d["time_constant_s"] = c.time_constant_s;
    d["multiplicity"] = c.multiplicity;
    out.append(d);
  }
  return out;
}

const char* trace_state_name(fr_trace_state_t s) {
  static const char* const kNames[] = {"idle", "armed", "triggered", "done"};
  return kNames[s];
}

// The drive's status as the host's Link.status() gives it.
py::dict status_dict(LinkedRig& r) {
  const feedrig::port::DriveStatus s = r.drive().status();
  py::dict d;
  d["state"] = fr_state_name(s.state);
  d["faults"] = feedrig::port::fault_names(s.faults);
  d["first_fault"] = s.first_fault ? py::object(py::str(fr_fault_name(s.first_fault))) : py::none();
  d["limit_events"] = feedrig::port::limit_names(s.limits_seen);
  d["limit_ticks"] = s.limit_ticks;
  d["tick"] = s.tick;
  d["ticks_run"] = s.ticks_run;
  d["moves_done"] = s.moves_done;
  d["missing_samples"] = s.missing_total;
  d["params_applied"] = s.params_applied;
  d["params_refused"] = s.params_refused;
  d["trace_state"] = trace_state_name(s.trace_state);
  return d;
}

// The trace capture's description as Link.trace_info() gives it.
py::dict trace_info_dict(LinkedRig& r) {
  fr_trace_info_t info;
  fr_trace_info(&r.drive().axis().trace, &info);
  py::dict d;
  d["state"] = trace_state_name(info.state);
  std::vector<std::string> ch;
  for (int c = 0; c < info.n_channels; ++c) ch.emplace_back(fr_signal_name(static_cast<fr_signal_t>(info.signals[c])));
  d["channels"] = ch;
  d["n_samples"] = info.n_samples;
  d["first_tick"] = info.first_tick;
  d["trigger_tick"] = info.trigger_tick;
  d["pre_trigger"] = info.pre_trigger;
  d["decimation"] = info.decimation;
  d["tick_s"] = r.drive().axis().params.tick_s;
  return d;
}

// What Rig.run reads back after a test in process, as plain values (building a
// dict each for the status and the trace info cost a measurable part of a test):
// (trace state, samples captured, first tick, trigger tick, pre-trigger samples,
//  decimation, fault names, first fault name or None, limit event names); the
// fields of those names in status() and trace_info().
py::tuple test_outcome(LinkedRig& r) {
  fr_trace_info_t info;
  fr_trace_info(&r.drive().axis().trace, &info);
  const feedrig::port::DriveStatus s = r.drive().status();
  return py::make_tuple(trace_state_name(info.state), info.n_samples, info.first_tick, info.trigger_tick,
                        info.pre_trigger, info.decimation, feedrig::port::fault_names(s.faults),
                        s.first_fault ? py::object(py::str(fr_fault_name(s.first_fault))) : py::none(),
                        feedrig::port::limit_names(s.limits_seen));
}

// The whole finished capture in one copy: shape (samples, channels), one column
// per armed channel in arming order; a refusal dict when there is none.
py::object trace_rows(LinkedRig& r) {
  fr_trace_info_t info;
  const fr_trace_t* t = &r.drive().axis().trace;
  fr_trace_info(t, &info);
  if (info.state != FR_TRACE_DONE) return code_result(FR_E_STATE, "trace");
  py::array_t<double> out({static_cast<py::ssize_t>(info.n_samples), static_cast<py::ssize_t>(info.n_channels)});
  const int32_t n = fr_trace_read_rows(t, 0, info.n_samples, out.mutable_data());
  if (n < 0) return code_result(n, "trace");
  return std::move(out);
}

// LinkedRig.run_test's body (both of its Python forms).
py::object run_test_call(LinkedRig& r, const std::vector<std::string>& signals, uint32_t decimation,
                         uint32_t pre_trigger, uint32_t length, std::uint64_t seed, const std::string& kind,
                         double amplitude_m, double duration_s, double frequency_hz, double v_max_m_s,
                         double a_max_m_s2, double j_max_m_s3, std::uint32_t n_ticks, bool stop_on_fault) {
  const py::object none = py::none();
  const std::optional<fr_move_t> mv =
      make_move(kind, amplitude_m, duration_s, frequency_hz, v_max_m_s, a_max_m_s2, j_max_m_s3);
  if (!mv) return py::make_tuple(0, code_result(FR_E_ARG, "move.kind"), none, none);
  const LinkedRig::TestRun run = r.run_test(signals, decimation, pre_trigger, length, seed, *mv, n_ticks, stop_on_fault);
  if (!run.refusal.ok()) return py::make_tuple(run.ticks_run, refusal(run.refusal), none, none);
  py::tuple out = py::make_tuple(run.ticks_run, none, test_outcome(r), trace_rows(r));
  r.drive().disable();
  return out;
}

}  // namespace

PYBIND11_MODULE(_native, m) {
  m.doc() = "feedrig linked rig: firmware core + plant in one process";
  m.attr("FIRMWARE_VERSION") = FR_FIRMWARE_VERSION;
  m.attr("TRACE_CAPACITY") = FR_TRACE_CAPACITY;
  m.attr("TRACE_MAX_CHANNELS") = FR_TRACE_MAX_CHANNELS;
  py::register_exception<feedrig::sim::RigError>(m, "RigFileError", PyExc_ValueError);
  py::register_exception<feedrig::port::ParamFileError>(m, "DriveParamsError", PyExc_ValueError);
  feedrig::batch::register_batch(m);

  m.def("param_table", []() {
    py::list out;
    const fr_param_desc_t* t = fr_param_table();
    for (int i = 0; i < FR_PARAM_COUNT; ++i) {
      py::dict d;
      d["id"] = static_cast<int>(t[i].id);
      d["name"] = t[i].name;
      d["unit"] = t[i].unit;
      d["integer"] = t[i].type == FR_PT_U32;
      d["min"] = t[i].min;
      d["max"] = t[i].max;
      d["min_exclusive"] = (t[i].flags & FR_PF_MIN_EXCLUSIVE) != 0;
      d["default"] = t[i].def;
      d["disabled_only"] = (t[i].flags & FR_PF_DISABLED_ONLY) != 0;
      d["range"] = feedrig::port::describe_range(t[i]);
      d["doc"] = t[i].doc;
      out.append(d);
    }
    return out;
  });
  m.def("biquad_coefficients", [](int type, double f_hz, double zeta, double width_hz, double depth_db,
                                  double dt_s) {
    // the firmware's design of a setpoint / feedback filter (fr_biquad_design, docs/filters.md):
    // (b, a) with a[0] = 1; type 0 off gives the pass-through ([1, 0, 0], [1, 0, 0])
    if (type < 0 || type > 2) throw py::value_error("type must be 0 (off), 1 (low-pass) or 2 (notch)");
    const fr_biquad_coef_t c = fr_biquad_design(static_cast<fr_biquad_type_t>(type), f_hz, zeta, width_hz,
                                                depth_db, dt_s);
    return py::make_tuple(std::vector<double>{c.b0, c.b1, c.b2}, std::vector<double>{1.0, c.a1, c.a2});
  }, py::arg("type"), py::arg("f_hz"), py::arg("zeta"), py::arg("width_hz"), py::arg("depth_db"), py::arg("dt_s"));
  m.def("move_profile_s", [](const std::string& kind, double distance_m, double v_max_m_s, double a_max_m_s2,
                             double j_max_m_s3) {
    // the time a profiled move takes to reach its end (fr_move_profile_s)
    const std::optional<fr_move_t> mv = make_move(kind, distance_m, 1.0, 0.0, v_max_m_s, a_max_m_s2, j_max_m_s3);
    if (!mv) throw py::value_error("kind must be step, sine, trapezoid, excite or scurve");
    return fr_move_profile_s(&*mv);
  }, py::arg("kind"), py::arg("distance_m"), py::arg("v_max_m_s"), py::arg("a_max_m_s2"), py::arg("j_max_m_s3") = 0.0);
  m.def("error_codes", []() {
    // the firmware's result codes (fr_params.h) by name, and fr_strerror's text of each
    static const std::pair<const char*, int32_t> codes[] = {
        {"FR_OK", FR_OK}, {"FR_E_NAN", FR_E_NAN}, {"FR_E_RANGE", FR_E_RANGE},
        {"FR_E_INCONSISTENT", FR_E_INCONSISTENT}, {"FR_E_UNKNOWN", FR_E_UNKNOWN}, {"FR_E_STATE", FR_E_STATE},
        {"FR_E_NOT_INTEGER", FR_E_NOT_INTEGER}, {"FR_E_ARG", FR_E_ARG}, {"FR_E_BUSY", FR_E_BUSY}};
    py::dict d;
    for (const auto& [name, code] : codes) d[name] = py::make_tuple(code, std::string(fr_strerror(code)));
    return d;
  });
  m.def("strerror", [](int32_t code) { return std::string(fr_strerror(code)); }, py::arg("code"));
  m.def("move_kinds", []() {
    // the firmware's move kinds (fr_refgen.h fr_move_kind_t) by the names the host uses
    py::dict d;
    for (const char* k : {"step", "sine", "trapezoid", "excite", "scurve"})
      d[k] = static_cast<int>(make_move(k, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)->kind);
    return d;
  });
  m.def("signal_names", []() {
    std::vector<std::string> out;
    for (int s = 1; s < FR_SIG_COUNT; ++s) out.emplace_back(fr_signal_name(static_cast<fr_signal_t>(s)));
    return out;
  });
  m.def("rig_info", [](const std::string& path, std::optional<double> payload_kg) {
    return rig_info(load(path, payload_kg));
  }, py::arg("path"), py::arg("payload_kg") = py::none());
  m.def("rig_modes", [](const std::string& path, std::optional<double> payload_kg) {
    return mode_list(load(path, payload_kg).build_modal_model());
  }, py::arg("path"), py::arg("payload_kg") = py::none());
  m.def("rig_complex_modes", [](const std::string& path, std::optional<double> payload_kg,
                                const std::string& linearisation) {
    const feedrig::sim::Rig rig = load(path, payload_kg);
    return complex_mode_list(rig.build_modal_model(), guide_linearisation(rig, linearisation));
  }, py::arg("path"), py::arg("payload_kg") = py::none(), py::arg("linearisation") = "sliding");
  m.def("rig_state_matrix", [](const std::string& path, std::optional<double> payload_kg,
                               const std::string& linearisation) {
    const feedrig::sim::Rig rig = load(path, payload_kg);
    const Eigen::MatrixXd a = feedrig::sim::damped_state_matrix(rig.build_modal_model(),
                                                                 guide_linearisation(rig, linearisation));
    py::array_t<double> out({static_cast<py::ssize_t>(a.rows()), static_cast<py::ssize_t>(a.cols())});
    for (Eigen::Index r = 0; r < a.rows(); ++r)
      for (Eigen::Index c = 0; c < a.cols(); ++c) out.mutable_at(r, c) = a(r, c);
    return out;
  }, py::arg("path"), py::arg("payload_kg") = py::none(), py::arg("linearisation") = "sliding");
  m.def("export_modal", [](const std::string& path, std::optional<double> payload_kg, const std::string& out) {
    feedrig::sim::write_modal_file(load(path, payload_kg).build_modal_model(), out);
  }, py::arg("path"), py::arg("payload_kg"), py::arg("out"));
  m.def("rig_receptance", [](const std::string& path, std::optional<double> payload_kg, const std::string& at,
                             const std::string& force_at, const std::vector<double>& f_hz) {
    const auto h = feedrig::sim::receptance_m_per_n(load(path, payload_kg).build_modal_model(), at, force_at, f_hz);
    py::array_t<std::complex<double>> out(static_cast<py::ssize_t>(h.size()));
    std::copy(h.begin(), h.end(), out.mutable_data());
    return out;
  }, py::arg("path"), py::arg("payload_kg"), py::arg("at"), py::arg("force_at"), py::arg("f_hz"));
  m.def("identify_joint", [](const std::vector<double>& f_hz, const std::vector<double>& magnitude, double mass_kg) {
    const feedrig::sim::JointEstimate e = feedrig::sim::identify_joint_half_power(f_hz, magnitude, mass_kg);
    py::dict d;
    d["f_r_hz"] = e.f_r_hz;
    d["f1_hz"] = e.f1_hz;
    d["f2_hz"] = e.f2_hz;
    d["peak"] = e.peak;
    d["stiffness_n_per_m"] = e.stiffness_n_m;
    d["damping_ratio"] = e.damping_ratio;
    d["damping_n_s_per_m"] = e.damping_n_s_m;
    return d;
  }, py::arg("f_hz"), py::arg("magnitude"), py::arg("mass_kg"));
  // The plant's linear part as the simulator runs it, for the host's frequency-response
  // model: x[k+1] = ad x[k] + bd u_in[k] (the exact zero-order hold of the enabled stage,
  // input the inverter voltage command), and the sensor rows: encoder, interferometer
  // (mirror), current. With the drive parameters the rig gives the firmware.
  m.def("plant_model", [](const std::string& path, std::optional<double> payload_kg) {
    const feedrig::sim::Rig rig = load(path, payload_kg);
    const feedrig::sim::Plant plant = rig.make_plant();
    const feedrig::sim::PlantConfig& cfg = plant.config();
    const int nx = plant.n_states(), n = plant.n_modes();
    py::array_t<double> ad({nx, nx});
    py::array_t<double> bd(nx), c_enc(nx), c_ifm(nx), c_cur(nx);
    auto a = ad.mutable_unchecked<2>();
    auto b = bd.mutable_unchecked<1>();
    auto ce = c_enc.mutable_unchecked<1>();
    auto cm = c_ifm.mutable_unchecked<1>();
    auto cc = c_cur.mutable_unchecked<1>();
    const Eigen::VectorXd& phi_e = cfg.mechanics.shapes.at(cfg.encoder.point);
    const Eigen::VectorXd& phi_m = cfg.mechanics.shapes.at(cfg.interferometer.point);
    for (int r = 0; r < nx; ++r) {
      for (int c = 0; c < nx; ++c) a(r, c) = plant.ad_enabled()(r, c);
      b(r) = plant.bd_enabled()(r, 0);
      ce(r) = r < n ? phi_e[r] : 0.0;
      cm(r) = r < n ? phi_m[r] : 0.0;
      cc(r) = r == 2 * n ? 1.0 : 0.0;
    }
    py::dict d;
    d["ad"] = ad;
    d["bd"] = bd;
    d["c_encoder"] = c_enc;
    d["c_interferometer"] = c_ifm;
    d["c_current"] = c_cur;
    d["tick_s"] = plant.tick_s();
    d["n_modes"] = n;
    d["lag_s"] = cfg.power_stage.lag_s;
    d["interferometer_divider"] = cfg.interferometer.divider;
    d["nonlinear"] = py::make_tuple(cfg.friction.coulomb_n, cfg.motor.ripple_amplitude_n,
                                    cfg.power_stage.dead_time_s, cfg.power_stage.bus_voltage_v,
                                    cfg.encoder.resolution_m);
    const fr_params_t prm = feedrig::drive_params_for_rig(rig);
    py::dict pd;
    const fr_param_desc_t* t = fr_param_table();
    for (int i = 0; i < FR_PARAM_COUNT; ++i) pd[t[i].name] = fr_param_get(&prm, &t[i]);
    d["params"] = pd;
    return d;
  }, py::arg("path"), py::arg("payload_kg") = py::none());
  m.def("check_drive_params", [](const std::string& path) {
    feedrig::drive_params_for_rig(feedrig::sim::load_rig(path));
  });
  // The drive's parameter file for a rig (what `feedrig rig up` gives the drive):
  // the rig's [drive] section over the firmware defaults, tick_s = 1 / tick_hz.
  m.def("write_drive_params", [](const std::string& rig_path, const std::string& out) {
    const feedrig::sim::Rig rig = feedrig::sim::load_rig(rig_path);
    const fr_params_t p = feedrig::drive_params_for_rig(rig);
    const feedrig::port::Refusal r = feedrig::port::store_param_file(
        out, p,
        "derived from the rig file " + rig.path + " (rig " + rig.name +
            "): its [drive] section over the firmware defaults, tick_s = 1 / tick_hz");
    if (!r.ok()) throw std::runtime_error(r.reason);
  }, py::arg("rig_path"), py::arg("out"));
  // A drive parameter file as {name: value} (every parameter; DriveParamsError when refused).
  m.def("read_drive_params", [](const std::string& path) {
    const fr_params_t p = feedrig::port::load_param_file(path);
    py::dict d;
    const fr_param_desc_t* t = fr_param_table();
    for (int i = 0; i < FR_PARAM_COUNT; ++i) d[t[i].name] = fr_param_get(&p, &t[i]);
    return d;
  }, py::arg("path"));

  py::class_<LinkedRig>(m, "LinkedRig")
      .def(py::init([](const std::string& path, std::optional<double> payload_kg, std::uint64_t seed) {
             return new LinkedRig(load(path, payload_kg), seed);
           }),
           py::arg("path"), py::arg("payload_kg") = py::none(), py::arg("seed") = 0)
      .def("rig_info", [](const LinkedRig& r) { return rig_info(r.rig()); })
      .def("modes", [](const LinkedRig& r) { return mode_list(r.rig().build_modal_model()); })
      .def("read_params", [](LinkedRig& r) {
        py::dict d;
        const fr_params_t* p = fr_axis_params(&r.drive().axis());
        const fr_param_desc_t* t = fr_param_table();
        for (int i = 0; i < FR_PARAM_COUNT; ++i) d[t[i].name] = fr_param_get(p, &t[i]);
        return d;
      })
      .def("write_params", [](LinkedRig& r, const std::vector<std::pair<std::string, double>>& v) {
        return refusal(r.drive().write_params(v));
      })
      .def("enable", [](LinkedRig& r) { return code_result(r.drive().enable(), "enable"); })
      .def("disable", [](LinkedRig& r) { return code_result(r.drive().disable(), "disable"); })
      .def("clear_faults", [](LinkedRig& r) { return code_result(r.drive().clear_faults(), "clear_faults"); })
      .def("arm_trace", [](LinkedRig& r, const std::vector<std::string>& signals, uint32_t decimation,
                           uint32_t pre_trigger, uint32_t length) {
        return refusal(r.drive().arm_trace(signals, decimation, pre_trigger, length));
      })
      .def("start_move", [](LinkedRig& r, const std::string& kind, double amplitude_m, double duration_s,
                            double frequency_hz, double v_max_m_s, double a_max_m_s2, double j_max_m_s3) {
        const std::optional<fr_move_t> mv =
            make_move(kind, amplitude_m, duration_s, frequency_hz, v_max_m_s, a_max_m_s2, j_max_m_s3);
        if (!mv) return code_result(FR_E_ARG, "move.kind");
        return refusal(r.drive().start_move(*mv));
      }, py::arg("kind"), py::arg("amplitude_m"), py::arg("duration_s"), py::arg("frequency_hz") = 0.0,
         py::arg("v_max_m_s") = 0.0, py::arg("a_max_m_s2") = 0.0, py::arg("j_max_m_s3") = 0.0)
      .def("run_test", [](LinkedRig& r, const std::vector<std::string>& signals, uint32_t decimation,
                          uint32_t pre_trigger, uint32_t length, std::uint64_t seed, const std::string& kind,
                          double amplitude_m, double duration_s, double frequency_hz, double v_max_m_s,
                          double a_max_m_s2, std::uint32_t n_ticks, bool stop_on_fault) -> py::object {
        // Rig.run's whole sequence in one call (LinkedRig::run_test), then what
        // it reads back, then disable: (ticks run, None, test_outcome(), the
        // capture as read_trace_all() gives it), or (ticks run, the first
        // refusal, None, None). Positional arguments only: keyword parsing is a
        // measurable part of a linked run. (An S-curve's jerk limit: the form below.)
        return run_test_call(r, signals, decimation, pre_trigger, length, seed, kind, amplitude_m, duration_s,
                             frequency_hz, v_max_m_s, a_max_m_s2, 0.0, n_ticks, stop_on_fault);
      })
      .def("run_test", [](LinkedRig& r, const std::vector<std::string>& signals, uint32_t decimation,
                          uint32_t pre_trigger, uint32_t length, std::uint64_t seed, const std::string& kind,
                          double amplitude_m, double duration_s, double frequency_hz, double v_max_m_s,
                          double a_max_m_s2, std::uint32_t n_ticks, bool stop_on_fault,
                          double j_max_m_s3) -> py::object {
        // the same with the move's jerk limit last (Rig.run's form)
        return run_test_call(r, signals, decimation, pre_trigger, length, seed, kind, amplitude_m, duration_s,
                             frequency_hz, v_max_m_s, a_max_m_s2, j_max_m_s3, n_ticks, stop_on_fault);
      })
      .def("reset_plant", &LinkedRig::reset_plant, py::arg("seed"))
      .def("run_ticks", [](LinkedRig& r, std::uint32_t n, bool stop_on_fault) {
        return r.run_ticks(n, stop_on_fault);  // holds the GIL: nothing else may touch the axis meanwhile
      }, py::arg("n"), py::arg("stop_on_fault") = true)
      .def("set_external_force_n", [](LinkedRig& r, double f) { r.plant().set_external_force_n(f); })
      .def("status", &status_dict)
      .def("trace_info", &trace_info_dict)
      .def("read_trace", [](LinkedRig& r, uint32_t channel, uint32_t first, uint32_t count,
                            bool with_crc) -> py::object {
        // in process nothing crosses a wire: the CRC is optional here (the
        // split links always carry it)
        fr_trace_info_t info;
        fr_trace_info(&r.drive().axis().trace, &info);
        if (info.state == FR_TRACE_DONE && (first > info.n_samples || count > info.n_samples - first))
          return code_result(FR_E_RANGE, "trace");  // before allocating `count` samples
        py::array_t<double> out(count);
        uint32_t crc = 0;
        const int32_t n = fr_trace_read(&r.drive().axis().trace, channel, first, count, out.mutable_data(),
                                        with_crc ? &crc : nullptr);
        if (n < 0) return code_result(n, "trace");
        return py::make_tuple(out, with_crc ? py::object(py::int_(crc)) : py::none());
      }, py::arg("channel"), py::arg("first"), py::arg("count"), py::arg("with_crc") = true)
      .def("read_trace_all", &trace_rows)
      .def("plant_state", [](LinkedRig& r) {
        py::dict d;
        d["tick"] = r.plant().tick();
        d["motor_position_m"] = r.plant().motor_position_m();
        d["motor_velocity_m_s"] = r.plant().motor_velocity_m_s();
        d["current_a"] = r.plant().current_a();
        return d;
      });
}
