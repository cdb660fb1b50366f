#include "libcommon/memory.hpp"

#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace lm {

void advise_huge_pages(void* data, std::size_t bytes) {
  constexpr std::uintptr_t kHuge = std::uintptr_t{1} << 21;
  if (bytes < 2 * kHuge) return;
  const std::uintptr_t begin = (reinterpret_cast<std::uintptr_t>(data) + kHuge - 1) & ~(kHuge - 1);
  const std::uintptr_t end = (reinterpret_cast<std::uintptr_t>(data) + bytes) & ~(kHuge - 1);
  if (end <= begin) return;
#ifdef MADV_HUGEPAGE
  (void)madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);  // advice: failure changes nothing
#endif
}

void restart_with_huge_page_malloc() {
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  if (std::getenv("LM_NO_HUGE_PAGES") || (tunables && std::strstr(tunables, "glibc.malloc.hugetlb"))) return;
  // The arguments as the kernel holds them: NUL-separated.
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  const std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (all.empty()) return;
  std::vector<char*> argv;
  for (std::size_t i = 0; i < all.size(); i += std::strlen(all.c_str() + i) + 1)
    argv.push_back(const_cast<char*>(all.c_str() + i));
  argv.push_back(nullptr);
  const std::string value =
      tunables && *tunables ? std::string(tunables) + ":glibc.malloc.hugetlb=1" : "glibc.malloc.hugetlb=1";
  if (setenv("GLIBC_TUNABLES", value.c_str(), 1) != 0) return;
  execv("/proc/self/exe", argv.data());
  unsetenv("GLIBC_TUNABLES");  // the exec failed: go on as we are, and leave the environment as it was
  if (tunables) setenv("GLIBC_TUNABLES", tunables, 1);
}

void use_one_malloc_arena() { (void)mallopt(M_ARENA_MAX, 1); }  // advice: a refusal changes nothing

void reuse_freed_heap() {
  // Advice, each: a refusal changes nothing but the speed.
  (void)mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's ceiling for it on 64-bit
  (void)mallopt(M_TRIM_THRESHOLD, 1 << 30);
  (void)mallopt(M_TOP_PAD, 64 << 20);
}

void release_free_heap() { malloc_trim(0); }

}  // namespace lm
