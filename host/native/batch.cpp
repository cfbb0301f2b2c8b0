// feedrig._native: the batch evaluation path of the tuner on the linked rig.
//
// BatchEvaluator holds one set of linked rigs (one per payload) per thread and
// scores a population's gain sets in one call with the GIL released: per gain
// set and payload it makes exactly the native calls one Rig.run of
// feedrig.tuning's _RigSet makes (write_params, then LinkedRig::run_test, the
// outcome, disable), reads the capture and computes the step metrics and the
// paper fitness natively (step_metrics.hpp, bit for bit feedrig.metrics'). The
// firmware and plant code are the linked rig's, unchanged. Every test starts
// from rest with the plant re-seeded, so a result depends on the gain set
// alone, not on which thread ran it, nor in which order: the threads take gain
// sets from a shared counter and write each result at its index.
//
// What the batch path does not score itself it marks kFallback (a refused gain
// set, a capture that is not complete, a run ended by a transport fault): the
// Python side runs those through the ordinary path, which gives the same
// result it always did (the refusal's text, the retry, the error).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "drive_service.hpp"
#include "feedrig/sim/rig.hpp"
#include "linked_rig.hpp"
#include "step_metrics.hpp"

namespace py = pybind11;

namespace feedrig::batch {

namespace {

enum Status : std::int8_t { kOk = 0, kFault = 1, kFallback = 2 };

// One gain set on one payload.
struct LoadResult {
  std::int8_t status = kFallback;
  bool has_metrics = false;  // a faulted run with >= 2 samples, or a complete one
  std::uint32_t fault_bits = 0;   // the trace outcome's faults (before disable)
  std::uint32_t first_fault = 0;  // the status's first fault (after disable), 0 none
  std::uint32_t tick = 0;         // the status's tick (after disable)
  StepMetrics m;
};

struct Config {
  std::vector<std::string> channels;
  std::uint32_t decimation = 1, pre_trigger = 0, length = 0, n_ticks = 0;
  std::uint64_t seed = 0;
  fr_move_t move{};
  double tick_s = 0.0;
  double amplitude_m = 0.0;
  int ref_col = -1, y_col = -1, cur_col = -1;
  std::uint32_t transport_bits = 0;
};

class BatchEvaluator {
 public:
  BatchEvaluator(const std::string& path, const std::vector<std::optional<double>>& payloads, std::uint64_t seed,
                 const std::vector<std::pair<std::string, double>>& params, int threads)
      : seed_(seed) {
    if (threads < 1) throw std::invalid_argument("threads must be >= 1 (got " + std::to_string(threads) + ")");
    if (payloads.empty()) throw std::invalid_argument("payloads must not be empty");
    sim::Rig base = sim::load_rig(path);
    std::vector<sim::Rig> rigs;
    for (const auto& p : payloads) rigs.push_back(p ? base.with_payload(*p) : base);
    tick_s_ = 1.0 / base.tick_hz;
    for (int k = 0; k < threads; ++k) {
      std::vector<std::unique_ptr<LinkedRig>> set;
      for (const auto& r : rigs) {
        auto lr = std::make_unique<LinkedRig>(r, seed);
        const port::Refusal ref = lr->drive().write_params(params);
        if (!ref.ok()) throw std::invalid_argument(ref.reason);
        set.push_back(std::move(lr));
      }
      sets_.push_back(std::move(set));
    }
    for (std::uint32_t b = 0; b < 32; ++b) {
      const auto names = port::fault_names(1u << b);
      for (const auto& nm : names) {
        if (nm == "watchdog" || nm == "tick_sequence" || nm == "external") transport_bits_ |= 1u << b;
      }
    }
  }

  int threads() const { return static_cast<int>(sets_.size()); }
  // gain sets each thread took in the last evaluate() (thread 0 is the calling one)
  const std::vector<std::size_t>& last_counts() const { return last_counts_; }
  std::size_t loads() const { return sets_.front().size(); }
  double tick_s() const { return tick_s_; }

  // gains: (N, G) with G = names.size(); returns one LoadResult per (gain set, payload) in
  // row-major order; loads past the first infeasible one are not run (status kFallback,
  // runs[i] counts those run)
  void evaluate(const double* gains, std::size_t n, const std::vector<std::string>& names, const Config& cfg,
                bool combine_stops, std::vector<LoadResult>& out, std::vector<std::uint8_t>& runs,
                std::vector<std::uint8_t>& fallback) {
    const std::size_t nl = loads();
    out.assign(n * nl, LoadResult{});
    runs.assign(n, 0);
    fallback.assign(n, 0);
    std::atomic<std::size_t> next{0};
    last_counts_.assign(sets_.size(), 0);
    std::exception_ptr err;
    std::mutex err_mu;
    auto work = [&](std::size_t k) {
      try {
        auto& set = sets_[k];
        std::vector<double> cols(static_cast<std::size_t>(cfg.length) * 4 + 16);
        std::vector<double> rows;
        std::vector<std::pair<std::string, double>> values(names.size());
        for (std::size_t g = 0; g < names.size(); ++g) values[g].first = names[g];
        for (std::size_t i = next.fetch_add(1); i < n; i = next.fetch_add(1)) {
          ++last_counts_[k];
          for (std::size_t g = 0; g < names.size(); ++g) values[g].second = gains[i * names.size() + g];
          for (std::size_t l = 0; l < nl; ++l) {
            LoadResult& res = out[i * nl + l];
            if (!run_one(*set[l], values, cfg, res, cols, rows)) {
              fallback[i] = 1;
              break;
            }
            runs[i] = static_cast<std::uint8_t>(runs[i] + 1);
            const bool infeasible = res.status == kFault || !res.m.finite;
            if (infeasible && combine_stops) break;
          }
        }
      } catch (...) {
        std::lock_guard<std::mutex> lk(err_mu);
        if (!err) err = std::current_exception();
        next.store(n);
      }
    };
    {
      py::gil_scoped_release nogil;
      const std::size_t nt = std::min<std::size_t>(sets_.size(), std::max<std::size_t>(n, 1));
      std::vector<std::thread> pool;
      for (std::size_t k = 1; k < nt; ++k) pool.emplace_back(work, k);
      work(0);
      for (auto& th : pool) th.join();
    }
    if (err) std::rethrow_exception(err);
  }

 private:
  // One Rig.run of the step and its scoring; false: leave it to the Python path.
  bool run_one(LinkedRig& r, const std::vector<std::pair<std::string, double>>& values, const Config& cfg,
               LoadResult& res, std::vector<double>& cols, std::vector<double>& rows) {
    if (!r.drive().write_params(values).ok()) return false;  // refused: the Python path says why
    const LinkedRig::TestRun run =
        r.run_test(cfg.channels, cfg.decimation, cfg.pre_trigger, cfg.length, seed_, cfg.move, cfg.n_ticks, true);
    if (!run.refusal.ok()) {
      r.drive().disable();
      return false;
    }
    fr_trace_info_t info;
    const fr_trace_t* tr = &r.drive().axis().trace;
    fr_trace_info(tr, &info);
    const port::DriveStatus before = r.drive().status();
    const std::uint32_t faults = before.faults;
    const bool done = info.state == FR_TRACE_DONE;
    std::uint32_t n = 0;
    if (done) {
      n = info.n_samples;
      rows.resize(static_cast<std::size_t>(n) * static_cast<std::size_t>(info.n_channels));
      if (n > 0 && fr_trace_read_rows(tr, 0, n, rows.data()) < 0) {
        r.drive().disable();
        return false;
      }
    }
    r.drive().disable();
    const port::DriveStatus after = r.drive().status();
    if (!done || (faults == 0 && n != cfg.length)) {
      // Rig.run raises TraceError; _RigSet._run scores a fault from the status, or raises
      if (after.faults == 0 || (after.faults & ~cfg.transport_bits) == 0) return false;
      res.status = kFault;
      res.fault_bits = after.faults;
      res.first_fault = after.first_fault;
      res.tick = after.tick;
      res.has_metrics = false;
      return true;
    }
    if (faults != 0 && (faults & ~cfg.transport_bits) == 0) return false;  // a transport fault: retried there
    // the trace's time axis as Trace.t_s computes it, and the fitness channels as columns
    const std::int64_t d = static_cast<std::int32_t>(info.first_tick - info.trigger_tick);
    const double base = static_cast<double>(d) * cfg.tick_s;
    const double sp = cfg.tick_s * static_cast<double>(info.decimation);
    const std::size_t nc = static_cast<std::size_t>(info.n_channels);
    cols.resize(static_cast<std::size_t>(n) * 6);
    double* t = cols.data();
    double* ref = t + n;
    double* y = ref + n;
    double* cur = cfg.cur_col >= 0 ? y + n : nullptr;
    double* scratch = y + 2 * static_cast<std::size_t>(n);
    for (std::uint32_t k = 0; k < n; ++k) {
      t[k] = base + static_cast<double>(k) * sp;
      ref[k] = rows[k * nc + static_cast<std::size_t>(cfg.ref_col)];
      y[k] = rows[k * nc + static_cast<std::size_t>(cfg.y_col)];
      if (cur) cur[k] = rows[k * nc + static_cast<std::size_t>(cfg.cur_col)];
    }
    if (faults != 0) {
      res.status = kFault;
      res.fault_bits = faults;
      res.first_fault = after.first_fault;
      res.tick = after.tick;
      if (n >= 2) {
        res.m = step_metrics(t, ref, y, cur, n, 0.0, cfg.amplitude_m, true, MetricWeights{}, scratch);
        res.has_metrics = true;
      }
      return true;
    }
    res.status = kOk;
    res.m = step_metrics(t, ref, y, cur, n, 0.0, cfg.amplitude_m, false, MetricWeights{}, scratch);
    res.has_metrics = true;
    return true;
  }

 public:
  std::uint32_t transport_bits_ = 0;

 private:
  std::uint64_t seed_;
  double tick_s_ = 0.0;
  std::vector<std::vector<std::unique_ptr<LinkedRig>>> sets_;
  std::vector<std::size_t> last_counts_;
};

py::dict metrics_dict(const StepMetrics& m) {
  py::dict d;
  d["step_start_s"] = m.step_start_s;
  d["amplitude_m"] = m.amplitude_m;
  d["test_length_s"] = m.test_length_s;
  d["finite"] = m.finite;
  d["faulted"] = m.faulted;
  d["peak_current_a"] = m.has_current ? py::object(py::float_(m.peak_current_a)) : py::none();
  d["settling_time_s"] = m.settling_time_s;
  d["settling_time_5pct_s"] = m.settling_time_5pct_s;
  d["settled"] = m.settled;
  d["settled_5pct"] = m.settled_5pct;
  d["overshoot_pct"] = m.overshoot_pct;
  d["rise_time_s"] = m.rise_time_s;
  d["rise_reached"] = m.rise_reached;
  d["iae"] = m.iae;
  d["itae"] = m.itae;
  d["iso"] = m.iso;
  d["steady_state_error_m"] = m.steady_state_error_m;
  d["fitness"] = m.fitness;
  return d;
}

using Arr = py::array_t<double, py::array::c_style | py::array::forcecast>;

}  // namespace

void register_batch(py::module_& m) {
  m.def(
      "step_metrics",
      [](const Arr& t, const Arr& r, const Arr& y, std::optional<Arr> cur, double step_start_s, double amplitude_m,
         bool faulted, double band, double w1, double w2, double w3) {
        const auto n = static_cast<std::size_t>(t.size());
        if (t.ndim() != 1 || r.ndim() != 1 || y.ndim() != 1 || (cur && cur->ndim() != 1))
          throw std::invalid_argument("step_metrics: 1-D arrays only");
        if (static_cast<std::size_t>(r.size()) != n || static_cast<std::size_t>(y.size()) != n ||
            (cur && static_cast<std::size_t>(cur->size()) != n))
          throw std::invalid_argument("step_metrics: arrays of the same length only");
        std::vector<double> scratch(n + 1);
        MetricWeights w{band, w1, w2, w3};
        return metrics_dict(step_metrics(t.data(), r.data(), y.data(), cur ? cur->data() : nullptr, n, step_start_s,
                                         amplitude_m, faulted, w, scratch.data()));
      },
      py::arg("t_s"), py::arg("ref_m"), py::arg("y_m"), py::arg("current_a"), py::arg("step_start_s"),
      py::arg("amplitude_m"), py::arg("faulted") = false, py::arg("band") = 0.02, py::arg("w1") = 0.999,
      py::arg("w2") = 10.0, py::arg("w3") = 1.0,
      "feedrig.metrics.step_metrics with step_start_s and amplitude_m given, natively (bit for bit)");

  py::class_<BatchEvaluator>(m, "BatchEvaluator")
      .def(py::init<const std::string&, const std::vector<std::optional<double>>&, std::uint64_t,
                    const std::vector<std::pair<std::string, double>>&, int>(),
           py::arg("path"), py::arg("payloads"), py::arg("seed"), py::arg("params"), py::arg("threads"))
      .def_property_readonly("threads", &BatchEvaluator::threads)
      .def_property_readonly("loads", &BatchEvaluator::loads)
      .def_property_readonly("last_counts", &BatchEvaluator::last_counts,
                             "gain sets each thread took in the last evaluate() (thread 0: the calling one)")
      .def(
          "evaluate",
          [](BatchEvaluator& be, const Arr& gains, const std::vector<std::string>& names,
             const std::vector<std::string>& channels, std::uint32_t decimation, std::uint32_t pre_trigger,
             std::uint32_t length, std::uint32_t n_ticks, double amplitude_m, double duration_s,
             bool combine_stops) {
            if (gains.ndim() != 2 || static_cast<std::size_t>(gains.shape(1)) != names.size())
              throw std::invalid_argument("gains must have shape (N, len(names))");
            Config cfg;
            cfg.channels = channels;
            cfg.decimation = decimation;
            cfg.pre_trigger = pre_trigger;
            cfg.length = length;
            cfg.n_ticks = n_ticks;
            cfg.tick_s = be.tick_s();
            cfg.amplitude_m = amplitude_m;
            cfg.transport_bits = be.transport_bits_;
            cfg.move.kind = FR_MOVE_STEP;
            cfg.move.amplitude_m = amplitude_m;
            cfg.move.duration_s = duration_s;
            for (std::size_t c = 0; c < channels.size(); ++c) {
              if (channels[c] == "ref_m") cfg.ref_col = static_cast<int>(c);
              if (channels[c] == "encoder_m") cfg.y_col = static_cast<int>(c);
              if (channels[c] == "i_meas_a") cfg.cur_col = static_cast<int>(c);
            }
            if (cfg.ref_col < 0 || cfg.y_col < 0) throw std::invalid_argument("channels must include ref_m and encoder_m");
            const auto n = static_cast<std::size_t>(gains.shape(0));
            std::vector<LoadResult> out;
            std::vector<std::uint8_t> runs, fallback;
            be.evaluate(gains.data(), n, names, cfg, combine_stops, out, runs, fallback);
            // per (gain set, payload): (status, fault names, first fault, tick, metrics or None)
            py::list results;
            const std::size_t nl = be.loads();
            for (std::size_t i = 0; i < n; ++i) {
              if (fallback[i]) {
                results.append(py::none());
                continue;
              }
              py::list loads;
              for (std::size_t l = 0; l < runs[i]; ++l) {
                const LoadResult& r = out[i * nl + l];
                py::object mets = r.has_metrics ? py::object(metrics_dict(r.m)) : py::none();
                if (r.status == kFault) {
                  loads.append(py::make_tuple(
                      true, port::fault_names(r.fault_bits),
                      r.first_fault ? py::object(py::str(fr_fault_name(r.first_fault))) : py::none(), r.tick,
                      mets));
                } else {
                  loads.append(py::make_tuple(false, py::none(), py::none(), 0, mets));
                }
              }
              results.append(py::make_tuple(static_cast<int>(runs[i]), loads));
            }
            return results;
          },
          py::arg("gains"), py::arg("names"), py::arg("channels"), py::arg("decimation"), py::arg("pre_trigger"),
          py::arg("length"), py::arg("n_ticks"), py::arg("amplitude_m"), py::arg("duration_s"),
          py::arg("combine_stops"));
}

}  // namespace feedrig::batch
