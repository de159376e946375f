/* The 3-D export's driver: reads "energy_ft heading_to_go_deg" lines from
 * stdin and prints the return code of gtgen_eval, its ten outputs and
 * gtgen_guided_cl at h* + 500 ft, gamma* + 0.01 rad with 17 digits. Compiled
 * with the exported gtgen_table.c by c_export_3d_test.sh (C99, -Wall -Wextra
 * -Werror -pedantic). */
#include <stdio.h>

#include "gtgen_table.h"

#define DEG_TO_RAD (3.14159265358979323846 / 180.0)

int main(void) {
  double energy_ft, psi_deg, out[GTGEN_FUNCTIONS];
  int f;
  while (scanf("%lf %lf", &energy_ft, &psi_deg) == 2) {
    const int rc = gtgen_eval(energy_ft, psi_deg, out);
    printf("%d", rc);
    for (f = 0; f < GTGEN_FUNCTIONS; ++f) printf(" %.17g", out[f]);
    printf(" %.17g\n", gtgen_guided_cl(energy_ft, psi_deg * DEG_TO_RAD, out[GTGEN_H_FT] + 500.0,
                                       out[GTGEN_GAMMA_RAD] + 0.01));
  }
  return 0;
}
