/* A C host that only instantiates an FMU and prints PATH before and after (tests/test_fmu_errors.py):
   path_check DIR MODEL_IDENTIFIER GUID.  The status shim puts the build's Python first on PATH while
   pythonfmu starts its interpreter and must give the host its PATH back. */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
typedef struct { void* logger; void* (*a)(size_t, size_t); void (*f)(void*); void* s; void* e; } cbs;
static void lg(void* e, const char* n, int st, const char* c, const char* m, ...) { (void)e; (void)n; (void)c; printf("log %d %s\n", st, m); }
int main(int argc, char** argv) {
  char p[4096]; snprintf(p, sizeof p, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
  void* lib = dlopen(p, RTLD_NOW | RTLD_LOCAL); if (!lib) { printf("dlopen %s\n", dlerror()); return 2; }
  void* (*inst)(const char*, int, const char*, const char*, const cbs*, int, int) = dlsym(lib, "fmi2Instantiate");
  void (*fr)(void*) = dlsym(lib, "fmi2FreeInstance");
  cbs cb = {(void*)lg, calloc, free, NULL, NULL};
  char uri[4200]; snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
  printf("PATH before %s\n", getenv("PATH"));
  void* c = inst("x", 1, argv[3], uri, &cb, 0, 0);
  printf("instance %s; PATH after %s\n", c ? "ok" : "NULL", getenv("PATH"));
  if (c) fr(c);
  return 0;
}
