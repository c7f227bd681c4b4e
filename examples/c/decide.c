/* Decide every mode of a CSV file with the SSC function generated from rules/crosswalk.ssc.
 *
 * Input: a header line, then one mode per line: d_car,v_car,d_ped,v_ped,light (light by name).
 * Output: one CSV line per mode: the deciding rule (or otherwise / fallback), the reason of a
 * fallback, and the allowed throttle values separated by '|'.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "crosswalk.h"

static int32_t light_index(const char *name)
{
    int32_t i;
    for (i = 0; i < CROSSWALK_LIGHT_N; ++i)
        if (strcmp(name, crosswalk_light_members[i]) == 0) return i;
    return -1; /* not a member: the decision is the fallback, with reason unknown_member */
}

int main(int argc, char **argv)
{
    char line[512];
    FILE *in;
    int n = 0;
    if (argc != 2) {
        fprintf(stderr, "usage: %s MODES.csv\n", argv[0]);
        return 2;
    }
    in = fopen(argv[1], "r");
    if (!in) {
        perror(argv[1]);
        return 2;
    }
    printf("rule,reason,allowed_throttle\n");
    while (fgets(line, sizeof line, in)) {
        crosswalk_mode m;
        crosswalk_decision d;
        char light[64];
        int j, first = 1;
        if (n++ == 0) continue; /* the header */
        if (sscanf(line, "%lf,%lf,%lf,%lf,%63[^,\r\n]", &m.d_car, &m.v_car, &m.d_ped, &m.v_ped, light) != 5) {
            fprintf(stderr, "%s:%d: expected d_car,v_car,d_ped,v_ped,light\n", argv[1], n);
            fclose(in);
            return 2;
        }
        m.light = light_index(light);
        crosswalk_decide(&m, &d);
        printf("%s,%s,", d.rule >= 0 ? crosswalk_rule_names[d.rule] : d.rule == CROSSWALK_RULE_OTHERWISE ? "otherwise" : "fallback",
               crosswalk_reason_name(d.reason));
        for (j = 0; j < CROSSWALK_THROTTLE_N; ++j) {
            if (!d.masks.throttle[j]) continue;
            printf("%s%g", first ? "" : "|", crosswalk_throttle_values[j]);
            first = 0;
        }
        printf("\n");
    }
    fclose(in);
    return 0;
}
