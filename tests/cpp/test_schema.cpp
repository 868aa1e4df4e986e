// The schemas declared once: the ControllerParams field table drives validate() (a bad value of
// every field is rejected naming it, its value and its range; a value inside the range passes),
// the enums' names parse back, the status bit list is complete and contiguous, and the step
// record of simulate() is the table of columns evaluated on the controller's diagnostics.
#include <doctest/doctest.h>

#include <safetrack/safetrack.hpp>

#include <cmath>
#include <limits>
#include <set>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

using namespace safetrack;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string error_of(const ControllerParams& p) {
  try {
    validate(p);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

// A value outside the field's range (and its printed name).
template <class M>
void make_bad(M& v, const Interval& r, std::string& name) {
  if constexpr (std::is_same_v<M, double>) {
    v = kNaN;
    (void)r;
  } else if constexpr (std::is_same_v<M, std::size_t>) {
    v = r.lo > 0.0 ? 0 : static_cast<std::size_t>(r.hi) + 1;
  } else if constexpr (std::is_same_v<M, BoundArray>) {
    v[b2l] = -1.0;
    name += "[2l]";
  } else if constexpr (std::is_same_v<M, PerformanceParams>) {
    v.mu = -1.0;
    name += ".mu";
  } else {
    static_assert(std::is_enum_v<M>);
    v = static_cast<M>(99);
  }
}

// A valid value different from the default.
template <class M>
void make_other(M& v, const Interval& r) {
  if constexpr (std::is_same_v<M, double>) {
    v = std::isinf(v) ? 7.0 : 0.5 * v;
    REQUIRE(r.contains(v));
  } else if constexpr (std::is_same_v<M, std::size_t>) {
    v = v / 2;
    REQUIRE(r.contains(static_cast<double>(v)));
  } else if constexpr (std::is_same_v<M, BoundArray>) {
    for (double& x : v) x = 0.5 + x;
  } else if constexpr (std::is_same_v<M, PerformanceParams>) {
    v = PerformanceParams{0.5 * v.rho_0, 0.5 * v.rho_inf, 0.5 * v.mu, 0.5 * v.delta_r, v.delta_l};
  } else {
    v = EnumInfo<M>::values[EnumInfo<M>::size - 1].value;
  }
}

}  // namespace

TEST_CASE("schema: every ControllerParams field rejects a bad value naming it, value, range") {
  std::set<std::string> names;
  std::size_t n = 0;
  for_each_field(kControllerParamFields, [&](const auto& f) {
    CAPTURE(f.name);
    CHECK(names.insert(f.name).second);  // unique
    CHECK(std::string(f.doc).size() > 5);
    CHECK(std::string(f.unit).size() > 0);
    ControllerParams p;
    std::string name = f.name;
    make_bad(p.*(f.member), f.range, name);
    const std::string msg = error_of(p);
    CAPTURE(msg);
    CHECK(msg.rfind(name + " = ", 0) == 0);  // the message starts with the parameter's name
    CHECK(msg.find("allowed: ") != std::string::npos);
    CHECK_THROWS_AS(Controller{p}, std::invalid_argument);
    ControllerParams q;
    make_other(q.*(f.member), f.range);
    CHECK(error_of(q).empty());
    ++n;
  });
  CHECK(n == field_count(kControllerParamFields));
  CHECK(names.count("kappa_1") == 1);
  CHECK(names.count("max_obstacles") == 1);
}

TEST_CASE("schema: ranges print as before") {
  CHECK(ranges::positive.str() == "(0, inf)");
  CHECK(ranges::positive_or_inf.str() == "(0, inf]");
  CHECK(ranges::non_negative.str() == "[0, inf)");
  CHECK(ranges::capacity.str() == "[1, 1000000]");
  CHECK(ranges::positive_or_inf.contains(kInf));
  CHECK(!ranges::positive.contains(kInf));
  CHECK(!ranges::positive_or_inf.contains(kNaN));
  ControllerParams p;
  p.max_obstacles = 0;
  CHECK(error_of(p) == "max_obstacles = 0 is out of range; allowed: [1, 1000000]");
  p = {};
  p.perf_2.rho_0 = 0.05;
  CHECK(error_of(p) == "perf_2.rho_0 = 0.05 is out of range; allowed: (rho_inf = 0.1, inf)");
  p = {};
  p.method = static_cast<Method>(9);
  CHECK(error_of(p) == "method = 9 is out of range; allowed: proposed, inflexible, no_filter, safe");
}

TEST_CASE("schema: enum names parse back") {
  auto check = [](auto tag) {
    using E = decltype(tag);
    std::set<std::string> seen;
    for (const auto& v : EnumInfo<E>::values) {
      CHECK(seen.insert(v.name).second);
      E back{};
      CHECK(enum_parse(v.name, back));
      CHECK(back == v.value);
      CHECK(std::string(enum_name(v.value)) == v.name);
      CHECK(enum_valid(v.value));
    }
    E unchanged = EnumInfo<E>::values[0].value;
    CHECK(!enum_parse("no_such_value", unchanged));
    CHECK(unchanged == EnumInfo<E>::values[0].value);
    CHECK(!enum_valid(static_cast<E>(77)));
    CHECK(std::string(enum_name(static_cast<E>(77))) == "unknown");
  };
  check(Method{});
  check(SurgeLaw{});
  check(TauCombination{});
  check(Integrator{});
  CHECK(std::string(enum_name(Method::no_filter)) == "no_filter");
}

TEST_CASE("schema: status bits are one contiguous list") {
  std::uint32_t all = 0;
  for (std::size_t i = 0; i < status::kBitCount; ++i) {
    CHECK(status::kBits[i].value == (1u << i));
    CHECK(std::string(status::bit_name(status::kBits[i].value)) == status::kBits[i].name);
    all |= status::kBits[i].value;
  }
  CHECK(all == status::all_bits);
  CHECK((status::guarantee_lost & ~status::all_bits) == 0);
  CHECK(status::to_string(status::bound_violation | status::u_saturated) ==
        "bound_violation|u_saturated");
  CHECK(std::string(status::bit_name(1u << 20)) == "unknown");
}

TEST_CASE("schema: the step record is the column table evaluated on the diagnostics") {
  const ControllerParams params;
  const Sinusoid ref;
  const std::vector<Obstacle> obstacles = {{Vec2(40, 5), Vec2::Zero(), 1.5, 2.5, 1.0}};
  const Pose start{-10.0, -8.0, kPi / 2};
  SimulationOptions opt;
  opt.t_final = 0.05;
  const SimulationResult r = simulate(params, ref, obstacles, start, opt);
  REQUIRE(r.rows() == 50);
  for (const ColumnInfo& c : kStepColumns) CHECK((r.*(c.member)).size() == r.rows());
  for (const ColumnInfo& c : kObstacleColumns) CHECK((r.*(c.member)).size() == r.rows());
  // Re-run the same steps by hand: each column equals its expression on the diagnostics.
  Controller ctrl(params);
  Pose pose = start;
  ctrl.reset(0.0, pose, ref.sample(0.0), obstacles);
  for (std::size_t k = 0; k < 3; ++k) {
    const double t = static_cast<double>(k) * opt.dt;
    const Command cmd = ctrl.step(t, pose, ref.sample(t), obstacles, opt.dt);
    const Diagnostics& d = ctrl.diagnostics();
    CHECK(d.pose.x == pose.x);
    SimulationResult one;
    one.n_obstacles = 1;
    one.record(pose, d);
    for (const ColumnInfo& c : kStepColumns) {
      CAPTURE(c.name);
      CHECK((one.*(c.member))[0] == (r.*(c.member))[k]);
    }
    CHECK(r.e1_upper[k] == d.err[0].ebar_r);
    CHECK(r.e1_lower[k] == -d.err[0].ebar_l);
    CHECK(r.eta_2l[k] == d.err[1].eta_l);
    CHECK(r.cbf_a[k] == d.a[0]);
    CHECK(r.status[k] == cmd.status);
    pose = integrate_rk4(pose, cmd.u, cmd.w, opt.dt);
  }
}
