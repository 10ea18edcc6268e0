// hct_rov_control._native: the compiled hot paths of hct_rov_control.
#include "bindings.hpp"

PYBIND11_MODULE(_native, mod) {
  mod.doc() = "The compiled hot paths of hct_rov_control: kinematics, the rigid body's wrenches, "
              "the actuator monitor's judging, the allocation QP step, forward kinetostatics, the "
              "observer, the state filter, the quintic segment's sample and the static capacity.";
  hct_rov::bind_kinematics(mod);  // first: the others take a Geometry
  hct_rov::bind_dynamics(mod);
  hct_rov::bind_health(mod);
  hct_rov::bind_allocation(mod);
  hct_rov::bind_kinetostatics(mod);
  hct_rov::bind_trajectory(mod);
  hct_rov::bind_capacity(mod);
}
