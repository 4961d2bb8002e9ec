/* feedthrough -- every input copied to its output (as the reference Feedthrough FMU); the engine
   refuses discrete inputs outside event mode for model exchange. */
#include "model.h"

static void update(Model *m) {
    V(Float64_continuous_output) = V(Float64_continuous_input) + V(Float64_fixed_parameter);
    V(Float64_discrete_output) = V(Float64_discrete_input) + V(Float64_tunable_parameter);
    V(Int32_output) = V(Int32_input);
    V(Boolean_output) = V(Boolean_input);
}

const ModelInterface MODEL = {.update = update};
