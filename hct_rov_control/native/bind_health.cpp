// Python bindings: the actuator monitor's judging core.
#include "bindings.hpp"
#include "health.hpp"

namespace py = pybind11;

namespace hct_rov {
namespace {

MonitorSettings settings_from(const py::dict& d) {
  const auto get = [&d](const char* name) { return d[name].cast<double>(); };
  return MonitorSettings{get("detection_time"), get("cable_min_command"),
                         get("cable_loss_fraction"), get("thrust_tolerance"),
                         get("thrust_tolerance_fraction"), get("thrust_settle_time"),
                         get("thruster_time_constant"), get("arming_time"),
                         get("telemetry_latency"), get("max_gap"), get("sample_timeout"),
                         get("take_up_time"), get("thruster_probe_force")};
}

}  // namespace

void bind_health(py::module_& mod) {
  py::enum_<Verdict>(mod, "Verdict")
      .value("NOTHING", Verdict::kNothing)
      .value("LOAD_LOST", Verdict::kLoadLost)
      .value("DUE", Verdict::kDue);

  py::class_<MonitorCore>(mod, "MonitorCore")
      .def(py::init([](Eigen::Index m, Eigen::Index p, const py::dict& settings) {
             if (m < 0 || p < 0) throw std::invalid_argument("m and p: expected >= 0");
             return MonitorCore(m, p, settings_from(settings));
           }), py::arg("m"), py::arg("p"), py::arg("settings"),
           "m cables, p thrusters; settings: health.HealthSettings as a dict.")
      .def_property_readonly("since", &MonitorCore::since, py::return_value_policy::reference_internal,
                             "First stamp of each actuator's disagreement [s] (m + p, NaN: none); "
                             "a writable view.")
      .def_property_readonly("agree", &MonitorCore::agree, py::return_value_policy::reference_internal,
                             "First stamp of each actuator's consistent evidence [s]; a writable view.")
      .def_property_readonly("t_low", &MonitorCore::t_low,
                             "The last judged window's lowest commanded tension [N] (m).")
      .def_property_readonly("f_low", &MonitorCore::f_low,
                             "... lowest force a healthy thruster reports [N] (p).")
      .def_property_readonly("f_high", &MonitorCore::f_high, "... and the highest [N] (p).")
      .def_property_readonly("lost", &MonitorCore::lost,
                             "The cables of the last LOAD_LOST verdict (m).")
      .def("hold", &MonitorCore::hold, py::arg("t"))
      .def("armed", &MonitorCore::armed, py::arg("t"))
      .def("in_take_up", &MonitorCore::in_take_up, py::arg("t"),
           "Whether the cables are still being taken up at t [s] after a load was let go.")
      .def("take_up", &MonitorCore::take_up, py::arg("t"),
           "A load let go of at t [s]: no cable is judged for take_up_time.")
      .def("forget_evidence", &MonitorCore::forget_evidence)
      .def("forget_commands_before", &MonitorCore::forget_commands_before, py::arg("t"))
      .def("command",
           [](MonitorCore& self, double stamp, InVector tensions, InVector thrusts,
              InModes modes) { return self.command(stamp, tensions, thrusts, modes); },
           py::arg("stamp"), py::arg("tensions"),
           py::arg("thrusts"), py::arg("modes"),
           "The commands sent at stamp [s]; False when already known.")
      .def("judge",
           [](MonitorCore& self, double now, double stamp, int stream, InVector values,
              bool probing) { return static_cast<int>(self.judge(now, stamp, stream, values, probing)); },
           py::arg("now"), py::arg("stamp"), py::arg("stream"),
           py::arg("values"), py::arg("probing"),
           "One sample (stream 0: load cells [N], 1: ESC telemetry [N]) judged at now [s]: "
           "the Verdict's value, an int (comparing enum members costs a microsecond each, "
           "twice a control step).");
}

}  // namespace hct_rov
