/* Host side of the replay: replay-host IN OUT computes the expected output file. */
#include <stdio.h>

#include "replay.h"

typedef struct {
    FILE *in;
    FILE *out;
} main_host_files_t;

static size_t main_host_read(void *ctx, void *buf, size_t len)
{
    return fread(buf, 1, len, ((main_host_files_t *)ctx)->in);
}

static int main_host_write(void *ctx, const void *buf, size_t len)
{
    return fwrite(buf, 1, len, ((main_host_files_t *)ctx)->out) == len ? 0 : -1;
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: replay-host INPUT OUTPUT\n");
        return 2;
    }
    main_host_files_t f = { fopen(argv[1], "rb"), fopen(argv[2], "wb") };
    if (f.in == NULL || f.out == NULL) {
        fprintf(stderr, "replay-host: cannot open %s or %s\n", argv[1], argv[2]);
        return 2;
    }
    replay_io_t io = { main_host_read, main_host_write, NULL, NULL, &f };
    int r = replay_run(&io);
    fclose(f.in);
    if (fclose(f.out) != 0 && r == 0) {
        r = -5;
    }
    if (r != 0) {
        fprintf(stderr, "replay-host: replay failed (%d)\n", r);
        return 1;
    }
    return 0;
}
