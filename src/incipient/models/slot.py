"""What a model offers the sliding-mode estimator's model slot.

A model provides ``sample_time_s``, ``input_names``, ``initial_state(exog0)``, ``channel_index(name)`` and
``estimator_kernel()`` -> (compiled loop, model arrays, model scalars), called as
``loop(y, exog, m, params, mem, gate, *arrays, model_state, *scalars, channel, filters..., outputs...)``.
"""

__all__ = ["fault_channel_index", "OUTPUT_CHANNEL"]

OUTPUT_CHANNEL = -1


def fault_channel_index(input_names, name, output_name=None):
    """Column of ``input_names`` that the fault enters, or OUTPUT_CHANNEL for 'output' (a sensor fault)."""
    if name == "output":
        return OUTPUT_CHANNEL
    if name not in input_names:
        hint = (f" (a fault of the output {name!r} itself, e.g. a sensor's, is the channel 'output')"
                if output_name is not None and name == output_name else "")
        raise ValueError(f"fault_channel must be one of {tuple(input_names) + ('output',)}, got {name!r}{hint}")
    return tuple(input_names).index(name)
