/* A minimal FMI 2.0 co-simulation host in C (no Python in it), used by
 * tests/test_fmi_hosts.py and described in docs/fmi_hosts.md.
 *
 *   fmi2_c_host UNZIPPED_FMU MODEL_IDENTIFIER GUID STEP N_STEPS [VR=VALUE ...] VR [VR ...]
 *
 * dlopens UNZIPPED_FMU/binaries/linux64/MODEL_IDENTIFIER.so, instantiates it
 * (co-simulation, logging on, messages to stderr), runs setupExperiment(0),
 * enterInitializationMode, sets the Real variables VR=VALUE (the declared
 * start values for all others), exitInitializationMode, then N_STEPS
 * doStep calls of STEP seconds, and after each step prints "t v1 v2 ..."
 * (the Real variables VR..., %.17g) to stdout.  Exit code 0 when every call
 * returned fmi2OK, 1 on a failed call, 2 on bad arguments or a load error.
 * It leaves with _exit() after flushing: pythonfmu 0.7.0 has a use-after-free
 * at process exit (TOOLCHAIN.md).
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "[%s status %d %s] ", name ? name : "?", (int)status, category ? category : "");
    vfprintf(stderr, message, ap);
    fprintf(stderr, "\n");
    va_end(ap);
}

static void *sym(void *lib, const char *name)
{
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "fmi2_c_host: missing symbol %s: %s\n", name, dlerror());
        fflush(stderr);
        _exit(2);
    }
    return f;
}

#define CHECK(call)                                                          \
    do {                                                                     \
        fmi2Status st_ = (call);                                             \
        if (st_ != fmi2OK) {                                                 \
            fprintf(stderr, "fmi2_c_host: %s returned status %d\n", #call, (int)st_); \
            fflush(stdout);                                                  \
            fflush(stderr);                                                  \
            _exit(1);                                                        \
        }                                                                    \
    } while (0)

int main(int argc, char **argv)
{
    if (argc < 7) {
        fprintf(stderr, "usage: %s UNZIPPED_FMU MODEL_IDENTIFIER GUID STEP N_STEPS [VR=VALUE ...] VR [VR ...]\n",
                argv[0]);
        return 2;
    }
    const char *dir = argv[1], *id = argv[2], *guid = argv[3];
    double h = atof(argv[4]);
    int n = atoi(argv[5]);
    int nvr = 0, nset = 0;
    fmi2ValueReference *vr = calloc((size_t)argc, sizeof *vr), *set_vr = calloc((size_t)argc, sizeof *set_vr);
    fmi2Real *val = calloc((size_t)argc, sizeof *val), *set_val = calloc((size_t)argc, sizeof *set_val);
    for (int i = 6; i < argc; ++i) {
        char *eq = strchr(argv[i], '=');
        if (eq) {
            set_vr[nset] = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
            set_val[nset++] = strtod(eq + 1, NULL);
        } else {
            vr[nvr++] = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
        }
    }

    char path[4096], uri[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmi2_c_host: cannot load %s: %s\n", path, dlerror());
        return 2;
    }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)sym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)sym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)sym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_ = (fmi2ExitInitializationModeTYPE *)sym(lib, "fmi2ExitInitializationMode");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)sym(lib, "fmi2DoStep");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)sym(lib, "fmi2GetReal");
    fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)sym(lib, "fmi2SetReal");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)sym(lib, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)sym(lib, "fmi2FreeInstance");

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("c_host", fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2True);
    if (!c) {
        fprintf(stderr, "fmi2_c_host: fmi2Instantiate failed\n");
        fflush(stderr);
        _exit(1);
    }
    CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(enter(c));
    if (nset > 0) CHECK(set_real(c, set_vr, (size_t)nset, set_val));
    CHECK(exit_(c));
    for (int k = 0; k < n; ++k) {
        double t = k * h;
        CHECK(do_step(c, t, h, fmi2True));
        CHECK(get_real(c, vr, (size_t)nvr, val));
        printf("%.17g", t + h);
        for (int i = 0; i < nvr; ++i) printf(" %.17g", val[i]);
        printf("\n");
    }
    CHECK(terminate(c));
    free_instance(c);
    fflush(stdout);
    fflush(stderr);
    _exit(0);
}
