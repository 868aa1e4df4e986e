// Heap-allocation counter by malloc interposition; see alloc_counter.hpp.
#include "alloc_counter.hpp"

#if defined(__GLIBC__) && !defined(SAFETRACK_BRIDGE_NO_ALLOC_COUNTER)

#include <cerrno>
#include <cstddef>
#include <unistd.h>

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
}

namespace {
// Static TLS of the executable (initial-exec): reading it never allocates.
__attribute__((tls_model("initial-exec"))) thread_local bool t_counting = false;
__attribute__((tls_model("initial-exec"))) thread_local std::int64_t t_count = 0;

inline void note() noexcept {
  if (t_counting) ++t_count;
}
}  // namespace

extern "C" {

void* malloc(std::size_t n) {
  note();
  return __libc_malloc(n);
}

void* calloc(std::size_t n, std::size_t size) {
  note();
  return __libc_calloc(n, size);
}

void* realloc(void* p, std::size_t n) {
  note();
  return __libc_realloc(p, n);
}

void* memalign(std::size_t alignment, std::size_t n) {
  note();
  return __libc_memalign(alignment, n);
}

void* aligned_alloc(std::size_t alignment, std::size_t n) {
  note();
  return __libc_memalign(alignment, n);
}

int posix_memalign(void** out, std::size_t alignment, std::size_t n) {
  // Same contract as glibc: alignment a power of two multiple of sizeof(void*).
  if (alignment % sizeof(void*) != 0 || (alignment & (alignment - 1)) != 0) return EINVAL;
  note();
  void* p = __libc_memalign(alignment, n);
  if (p == nullptr && n != 0) return ENOMEM;
  *out = p;
  return 0;
}

void* valloc(std::size_t n) {
  note();
  return __libc_memalign(static_cast<std::size_t>(sysconf(_SC_PAGESIZE)), n);
}

}  // extern "C"

namespace safetrack_bridge {
namespace alloc {
bool available() noexcept { return true; }
void enable(bool on) noexcept { t_counting = on; }
std::int64_t count() noexcept { return t_count; }
}  // namespace alloc
}  // namespace safetrack_bridge

#else

namespace safetrack_bridge {
namespace alloc {
bool available() noexcept { return false; }
void enable(bool) noexcept {}
std::int64_t count() noexcept { return 0; }
}  // namespace alloc
}  // namespace safetrack_bridge

#endif
