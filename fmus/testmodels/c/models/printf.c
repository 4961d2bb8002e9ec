/* printf -- logs as most FMI 1.0/2.0 exporters do: a printf format with its arguments, which the
   importer's variadic logger formats (model_log_args). Every doStep ends by logging
   "printf: '%s' finished step %d (100%% of it)" with "printf" and the new steps (1, 2, ...),
   status Warning, category logStatusWarning (passed on always). y = u. */
#include "model.h"

static void update(Model *m) { V(y) = V(u); }

static void cs_step_done(Model *m) {
    V(steps) += 1;
    model_log_args(m, ST_WARNING, "logStatusWarning", "printf: '%s' finished step %d (100%% of it)", "printf",
                   (int)V(steps));
}

const ModelInterface MODEL = {.update = update, .cs_step_done = cs_step_done};
