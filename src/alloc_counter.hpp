#pragma once
//! \file alloc_counter.hpp
//! Counts heap allocations made by the calling thread while counting is enabled on it.
//!
//! alloc_counter.cpp interposes malloc, calloc, realloc, posix_memalign, aligned_alloc, memalign
//! and valloc in the executable that links it (the dynamic linker resolves every library's calls,
//! liblcm's and glib's included, to these definitions); each forwards to glibc's __libc_*
//! implementation and, when the calling thread has counting enabled, increments a per-thread
//! counter. operator new goes through malloc, so it is counted too. Allocations made inside glibc
//! itself without the PLT (rare: e.g. its stdio buffers) are not seen.
//!
//! Built only where the interposition is supported (glibc); elsewhere available() is false and
//! count() stays 0.

#include <cstdint>

namespace safetrack_bridge {
namespace alloc {

//! True when the interposer is linked and active.
bool available() noexcept;
//! Enable or disable counting on the calling thread.
void enable(bool on) noexcept;
//! Allocations counted on the calling thread so far.
std::int64_t count() noexcept;

//! RAII: counts the allocations of the calling thread inside a scope.
class Scope {
 public:
  Scope() noexcept : start_(count()) { enable(true); }
  ~Scope() { enable(false); }
  Scope(const Scope&) = delete;
  Scope& operator=(const Scope&) = delete;
  std::int64_t allocations() const noexcept { return count() - start_; }

 private:
  std::int64_t start_;
};

}  // namespace alloc
}  // namespace safetrack_bridge
