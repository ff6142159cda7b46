/* bench_allreduce_mpi: the bare cost of the allreduce the data-parallel trainer makes once per
   iteration: n_params + 7 doubles (82,697 at the paper size), MPI_SUM in place (make mpi).
     mpirun -np P build_mpi/bench_allreduce_mpi [doubles]
   Prints the median of 7 batches of 50 calls, after 20 warm-up calls. */
#include <mpi.h>
#include <stdio.h>
#include <stdlib.h>

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

int main(int argc, char **argv)
{
    int rank, P, n = argc > 1 ? atoi(argv[1]) : 82697, k, b;
    double *x, t[7];
    MPI_Init(&argc, &argv);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &P);
    if (n < 1 || !(x = (double *)calloc((size_t)n, sizeof *x))) MPI_Abort(MPI_COMM_WORLD, 2);
    for (k = 0; k < 20; ++k) MPI_Allreduce(MPI_IN_PLACE, x, n, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
    for (b = 0; b < 7; ++b) {
        MPI_Barrier(MPI_COMM_WORLD);
        t[b] = MPI_Wtime();
        for (k = 0; k < 50; ++k)
            MPI_Allreduce(MPI_IN_PLACE, x, n, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
        t[b] = (MPI_Wtime() - t[b]) / 50;
    }
    qsort(t, 7, sizeof t[0], cmp_double);
    if (rank == 0)
        printf("allreduce of %d doubles (%.2f MB) over %d ranks: %.3f ms (median)\n", n,
               n * 8e-6, P, t[3] * 1e3);
    free(x);
    MPI_Finalize();
    return 0;
}
