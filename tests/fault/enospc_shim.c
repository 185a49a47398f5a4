/* Fault injection for tests: a full disk. Loaded with LD_PRELOAD, it makes write(), pwrite() and writev()
 * to files whose path contains $MIMICPOOL_ENOSPC_MATCH fail with ENOSPC once $MIMICPOOL_ENOSPC_AFTER bytes
 * (default 0) have been written to such files, the way a disk that fills up mid-write fails. Other files
 * (stdout, stderr, logs) are untouched. Used by tests/trainer/fault_test.cc. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <sys/uio.h>
#include <unistd.h>

static long long written_total = 0;

/* 1 when this write must fail; `size` bytes are about to go to `fd`. */
static int Full(int fd, size_t size) {
  const char* match = getenv("MIMICPOOL_ENOSPC_MATCH");
  if (!match || !*match || fd <= 2) return 0;
  char link[64], path[4096];
  snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
  const ssize_t n = readlink(link, path, sizeof path - 1);
  if (n <= 0) return 0;
  path[n] = 0;
  if (!strstr(path, match)) return 0;
  const char* after = getenv("MIMICPOOL_ENOSPC_AFTER");
  const long long limit = after ? atoll(after) : 0;
  if (written_total + (long long)size > limit) return 1;
  written_total += (long long)size;
  return 0;
}

ssize_t write(int fd, const void* buf, size_t count) {
  static ssize_t (*real)(int, const void*, size_t);
  if (!real) real = (ssize_t(*)(int, const void*, size_t))dlsym(RTLD_NEXT, "write");
  if (Full(fd, count)) {
    errno = ENOSPC;
    return -1;
  }
  return real(fd, buf, count);
}

ssize_t pwrite(int fd, const void* buf, size_t count, off_t offset) {
  static ssize_t (*real)(int, const void*, size_t, off_t);
  if (!real) real = (ssize_t(*)(int, const void*, size_t, off_t))dlsym(RTLD_NEXT, "pwrite");
  if (Full(fd, count)) {
    errno = ENOSPC;
    return -1;
  }
  return real(fd, buf, count, offset);
}

ssize_t pwrite64(int fd, const void* buf, size_t count, off_t offset) {
  static ssize_t (*real)(int, const void*, size_t, off_t);
  if (!real) real = (ssize_t(*)(int, const void*, size_t, off_t))dlsym(RTLD_NEXT, "pwrite64");
  if (Full(fd, count)) {
    errno = ENOSPC;
    return -1;
  }
  return real(fd, buf, count, offset);
}

ssize_t writev(int fd, const struct iovec* iov, int iovcnt) {
  static ssize_t (*real)(int, const struct iovec*, int);
  if (!real) real = (ssize_t(*)(int, const struct iovec*, int))dlsym(RTLD_NEXT, "writev");
  size_t count = 0;
  for (int i = 0; i < iovcnt; ++i) count += iov[i].iov_len;
  if (Full(fd, count)) {
    errno = ENOSPC;
    return -1;
  }
  return real(fd, iov, iovcnt);
}
