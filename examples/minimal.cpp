// Minimal closed loop: the paper's reference and obstacles, the safe law at 1 kHz, unicycle plant.
#include <safetrack/safetrack.hpp>

#include <cstdio>
#include <vector>

int main() {
  using namespace safetrack;
  ControllerParams params;            // the shipped `safe` preset (paper.toml; the default):
  params.method = Method::safe;       // (u, w) filtered together, funnels built at reset
  params.perf_1.rho_inf = 0.2;        // e1's steady band (the stand-off is derived from it)
  params.tau_scale = {0.0, 0.0, 0.0, 0.0};  // no tau: the auxiliary system absorbs the filter
  params.cos_e2_min = 0.5;            // the surge law's heading gate
  params.surge_weight = 1e4;          // the filter keeps u* before w*
  params.standoff_rate_ratio = 2.0;   // e1_n >= |p_d'| / (2 w_max)
  params.standoff_heading_jitter = 0.05;  // e1_n >= position_noise / 0.05 (a declared noise)
  params.return_rate = 2.0;           // L_1 [1/s] while nothing needs the room (3.18)
  params.u_max = 3.0;                 // [m/s]
  params.w_max = 2.0;                 // [rad/s]
  Controller controller(params);    // throws std::invalid_argument on a bad parameter

  const Sinusoid reference;         // p_d(t) = (0.5 t, -10 sin(0.05 t))
  std::vector<Obstacle> obstacles = {{Vec2(40, 5), Vec2::Zero(), 1.5, 2.5, 1.0},     // centre,
                                     {Vec2(70, -10), Vec2::Zero(), 1.5, 2.5, 1.0}};  // velocity,
  // radius R_o, margin rho_o, beta_o
  Pose pose{-10.0, -8.0, kPi / 2};
  const double dt = 1e-3;
  controller.reset(0.0, pose, reference.sample(0.0), obstacles);
  double min_h = 1e300;
  for (int k = 0; k < 200000; ++k) {             // 200 s
    const double t = k * dt;
    const Command cmd = controller.step(t, pose, reference.sample(t), obstacles, dt);
    if (cmd.status & status::guarantee_lost)
      std::printf("t=%.3f %s\n", t, status::to_string(cmd.status).c_str());
    for (double h : controller.diagnostics().h) min_h = std::min(min_h, h);
    pose = integrate_rk4(pose, cmd.u, cmd.w, dt);  // your robot here
  }
  const Diagnostics& d = controller.diagnostics();
  std::printf("e1 = %.3f m, e2 = %.4f rad, min h over the run = %.4f m^2\n", d.err[0].e,
              d.err[1].e, min_h);
  return 0;
}
