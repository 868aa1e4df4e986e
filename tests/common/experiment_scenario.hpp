#pragma once
// The experiment scenario as TOML text (line reference, one static obstacle "post", mecanum
// wheels, the controller of the experiment), shared by the bridge unit tests
// (tests/cpp/bridge/helpers.hpp) and the libFuzzer harnesses (tests/fuzz/fuzz_common.hpp).
#include <string>

namespace safetrack_test {

//! [scenario] named `name`, [reference], [robot], [robot.wheels], the obstacle "post", then
//! `obstacles` (more [[obstacles]] tables), then [controller] with `controller` appended.
inline std::string experiment_scenario_toml(const std::string& name,
                                            const std::string& obstacles = "",
                                            const std::string& controller = "") {
  return R"(
[scenario]
name = ")" + name + R"("
t0 = 0.0
t_final = 45.0
dt = 0.01

[reference]
type = "line"
start = [0.4, -0.2]
velocity = [0.0, 0.08]

[robot]
name = "robot"
initial_pose = [0.0, -0.5, 1.5707963267948966]

[robot.wheels]
type = "mecanum"
lx = 0.1
ly = 0.1
radius = 0.04
max_wheel_speed = 25.0

[[obstacles]]
name = "post"
position = [0.5, 1.2]
radius = 0.12
margin = 0.18
beta = 0.0056
)" + obstacles + R"(
[controller]
perf_1 = { rho_0 = 0.5, rho_inf = 0.05, mu = 0.2, delta_r = 0.6, delta_l = 0.2 }
perf_2 = { rho_0 = 1.0, rho_inf = 0.1, mu = 0.2, delta_r = 0.6, delta_l = 0.6 }
tau_scale = [0.25, 0.0, 1.0, 1.0]
iota = 12.0
tau_max = 2.0
u_max = 0.4
w_max = 2.0
)" + controller;
}

}  // namespace safetrack_test
