// A shipped valve with friction, spring, latency, inertia and damping moved by 20-40 %: the
// fourth valve a user's bench would differ by, for the fit's tests (simulated and emulated).
#pragma once

#include "envs/valve_params.h"

namespace valverl::testing {

inline ValveParams moved_valve(const ValveParams& base) {
  ValveParams v = base;
  v.name = "moved";
  v.plant.inertia *= 1.35;
  v.plant.viscous *= 1.3;
  v.plant.spring_rise *= 0.8;
  v.plant.spring_preload *= 1.2;
  v.plant.coulomb_opening *= 1.4;
  v.plant.coulomb_closing *= 0.75;
  v.plant.latency_s *= 1.3;
  return v;
}

}  // namespace valverl::testing
