// Downstream smoke test for the installed safetrack CMake package.
#include <safetrack/safetrack.hpp>
#include <safetrack/version.hpp>

#include <cmath>
#include <cstdio>

int main() {
  std::printf("safetrack %s (%d.%d.%d)\n", SAFETRACK_VERSION_STRING, SAFETRACK_VERSION_MAJOR,
              SAFETRACK_VERSION_MINOR, SAFETRACK_VERSION_PATCH);
  const double pi = std::acos(-1.0);
  const double wrapped = safetrack::wrap_angle(3.0 * pi);
  if (std::abs(wrapped - pi) > 1e-12) {
    std::printf("wrap_angle(3*pi) = %.17g, expected %.17g\n", wrapped, pi);
    return 1;
  }
  std::printf("wrap_angle(3*pi) = %.17g: OK\n", wrapped);
  return 0;
}
