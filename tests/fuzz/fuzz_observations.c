/* libFuzzer harness for the observation reader (make fuzz): parse-only, so it runs at tens of
   thousands of inputs a second. Each input goes to impinn_observations_parse (t_max = 500).
   Besides crashes, leaks and undefined behaviour, it stops (abort) on a broken contract:
     - a failure must leave *obs unchanged and name the source in a non-empty message;
     - what parses holds at least one row, every value finite, u and v in [0, 1], t in
       [0, 500], rows sorted by time with times[] and first[] describing them;
     - the rows written back as CSV with 17 digits parse to the same values (round trip).
   Seeds: tests/fuzz/corpus_observations/. */
#define IMPINN_IMPLEMENTATION
#include "../../impinn.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void fuzz_fail(const char *what)
{
    fprintf(stderr, "fuzz_observations: contract broken: %s\n", what);
    abort();
}

static void fuzz_check(const impinn_observations *o)
{
    size_t i;
    int j;
    if (o->n == 0 || o->n_times < 1 || o->first[0] != 0 || o->first[o->n_times] != o->n)
        fuzz_fail("sizes");
    for (i = 0; i < o->n; ++i) {
        const impinn_observation *r = o->rows + i;
        if (!(r->u >= 0 && r->u <= 1 && r->v >= 0 && r->v <= 1 && r->t >= 0 && r->t <= 500) ||
            r->V - r->V != 0 || (o->has_U ? r->U - r->U != 0 : r->U == r->U))
            fuzz_fail("a value out of range or not finite");
        if (i && r->t < r[-1].t) fuzz_fail("not sorted by time");
    }
    for (j = 0; j < o->n_times; ++j)
        for (i = o->first[j]; i < o->first[j + 1]; ++i)
            if (o->rows[i].t != o->times[j]) fuzz_fail("times[] and first[]");
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    impinn_observations o, back, keep;
    impinn_error e;
    impinn_result r;
    memset(&o, 0x5a, sizeof o);
    keep = o;
    e.message[0] = 0;
    r = impinn_observations_parse(&o, (const char *)data, size, "fuzz.csv", 500, &e);
    if (r != IMPINN_OK) {
        if (memcmp(&o, &keep, sizeof o) != 0) fuzz_fail("a failure changed *obs");
        if (!strstr(e.message, "fuzz.csv")) fuzz_fail("the message does not name the source");
        return 0;
    }
    fuzz_check(&o);
    {
        size_t i, cap = 128 * o.n + 16, len = 0;
        char *text = (char *)malloc(cap);
        if (!text) abort();
        len += (size_t)snprintf(text, cap, o.has_U ? "u,v,t,U,V\n" : "u,v,t,V\n");
        for (i = 0; i < o.n; ++i) {
            const impinn_observation *w = o.rows + i;
            len += (size_t)(o.has_U ? snprintf(text + len, cap - len, "%.17g,%.17g,%.17g,%.17g,%.17g\n",
                                               w->u, w->v, w->t, w->U, w->V)
                                    : snprintf(text + len, cap - len, "%.17g,%.17g,%.17g,%.17g\n",
                                               w->u, w->v, w->t, w->V));
        }
        memset(&back, 0, sizeof back);
        if (impinn_observations_parse(&back, text, len, "back", 500, &e) != IMPINN_OK ||
            back.n != o.n)
            fuzz_fail("the written rows do not parse back");
        for (i = 0; i < o.n; ++i)
            if (memcmp(&back.rows[i].u, &o.rows[i].u, 3 * sizeof(double)) != 0 ||
                back.rows[i].V != o.rows[i].V ||
                (o.has_U && back.rows[i].U != o.rows[i].U))
                fuzz_fail("round trip changed a value");
        impinn_observations_destroy(&back);
        free(text);
    }
    impinn_observations_destroy(&o);
    return 0;
}
