/* Reads energies [ft] from stdin, one a line, and prints for each the return
 * code of gtgen_eval and its five outputs with 17 digits, then
 * gtgen_guided_cl at h* + 1000 ft, gamma* + 0.01 rad. Compiled with the
 * exported gtgen_table.c by c_export_test.sh (C99, -Wall -Wextra -Werror
 * -pedantic). */
#include <stdio.h>

#include "gtgen_table.h"

int main(void) {
  double energy_ft, out[5];
  while (scanf("%lf", &energy_ft) == 1) {
    const int rc = gtgen_eval(energy_ft, out);
    printf("%d %.17g %.17g %.17g %.17g %.17g %.17g\n", rc, out[GTGEN_CL], out[GTGEN_H_FT],
           out[GTGEN_GAMMA_RAD], out[GTGEN_DCL_DH_PER_FT], out[GTGEN_DCL_DGAMMA_PER_RAD],
           gtgen_guided_cl(energy_ft, out[GTGEN_H_FT] + 1000.0, out[GTGEN_GAMMA_RAD] + 0.01));
  }
  return 0;
}
