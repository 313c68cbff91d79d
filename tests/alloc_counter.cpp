#include "alloc_counter.hpp"

#include <cstddef>
#include <cstdlib>

namespace {
// Thread-local, so a logger or gtest thread elsewhere cannot disturb a measurement.
thread_local int t_armed = 0;
thread_local long t_allocations = 0;
thread_local long t_frees = 0;
inline void noteAlloc() {
  if (t_armed > 0) ++t_allocations;
}
inline void noteFree(const volatile void* p) {
  if (t_armed > 0 && p != nullptr) ++t_frees;
}
}  // namespace

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
// Sanitizers own malloc: count through their allocation hooks instead of interposing.
// Declared here: GCC ships the sanitizer runtimes but not this header.
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, std::size_t),
                                                          void (*free_hook)(const volatile void*));
namespace {
void mallocHook(const volatile void*, std::size_t) { noteAlloc(); }
void freeHook(const volatile void* p) { noteFree(p); }
const int kHooksInstalled = __sanitizer_install_malloc_and_free_hooks(mallocHook, freeHook);
}  // namespace
#else
// glibc's own entry points, which the interposers below forward to.
extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t size);
void* __libc_memalign(std::size_t alignment, std::size_t size);
void __libc_free(void* p);
}

extern "C" {
void* malloc(std::size_t size) {
  noteAlloc();
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) {
  noteAlloc();
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) {
  noteAlloc();
  return __libc_realloc(p, size);
}
void* aligned_alloc(std::size_t alignment, std::size_t size) {
  noteAlloc();
  return __libc_memalign(alignment, size);
}
void* memalign(std::size_t alignment, std::size_t size) {
  noteAlloc();
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t size) {
  noteAlloc();
  void* p = __libc_memalign(alignment, size);
  if (p == nullptr) return 12;  // ENOMEM
  *out = p;
  return 0;
}
void free(void* p) {
  noteFree(p);
  __libc_free(p);
}
}
#endif

namespace tdvdc::test {

CountAllocations::CountAllocations() : alloc_start_(t_allocations), free_start_(t_frees) { ++t_armed; }
CountAllocations::~CountAllocations() { --t_armed; }
long CountAllocations::allocations() const { return t_allocations - alloc_start_; }
long CountAllocations::frees() const { return t_frees - free_start_; }

}  // namespace tdvdc::test
