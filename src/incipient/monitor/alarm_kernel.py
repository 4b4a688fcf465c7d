"""The alarm rule's compiled loop over the samples (:func:`incipient.monitor.alarms.scan_alarms` validates
its input and reads its events); in its own module so that commands that never scan (``monitor show``,
``report``) do not load numba."""

from numba import njit

__all__ = ["alarm_scan"]


@njit(cache=True)
def alarm_scan(t_s, f_hat, lo, hi, valid, threshold, clear, need_raise, need_clear, side, counts, times, ev_index,
               ev_kind, ev_sign, ev_since):
    """The alarm rule over the samples (module docstring): the bounds ``lo``/``hi`` (NaN: f̂ is used);
    ``side`` +1 or -1 raises alarms for faults of that sign only, 0 for either;
    ``counts`` = [active, pending_sign, pending_n, clearing_n] and ``times`` = [pending_since,
    clearing_since, raised_at], updated in place.  Writes each event's sample index, kind (0 raised, 1
    cleared), sign and the start of the run that confirmed it; returns the number of events."""
    active, psign, pn, cn = counts[0], counts[1], counts[2], counts[3]
    n_ev = 0
    for i in range(t_s.shape[0]):
        if not valid[i]:
            continue
        pos = lo[i] if lo[i] == lo[i] else f_hat[i]  # the bound nearest zero, as a positive fault reads it
        neg = -(hi[i] if hi[i] == hi[i] else f_hat[i])  # and as a negative one, sign turned
        if active == 0:
            s = 1 if pos > threshold else (-1 if neg > threshold else 0)
            if side != 0 and s != side:  # a fault that cannot take this sign
                s = 0
            if s == 0:
                psign, pn = 0, 0
                continue
            if s != psign:
                psign, pn = s, 0
                times[0] = t_s[i]
            pn += 1
            if pn >= need_raise:
                ev_index[n_ev], ev_kind[n_ev], ev_sign[n_ev], ev_since[n_ev] = i, 0, s, times[0]
                n_ev += 1
                active, psign, pn, cn = s, 0, 0, 0
                times[2] = t_s[i]
        else:
            b = pos if active > 0 else neg
            if b < clear:
                if cn == 0:
                    times[1] = t_s[i]
                cn += 1
                if cn >= need_clear:
                    ev_index[n_ev], ev_kind[n_ev], ev_sign[n_ev], ev_since[n_ev] = i, 1, active, times[1]
                    n_ev += 1
                    active, cn = 0, 0
            else:
                cn = 0
    counts[0], counts[1], counts[2], counts[3] = active, psign, pn, cn
    return n_ev
