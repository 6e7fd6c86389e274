//! `mca soak`: random faults of every kind on random references, on a virtual clock.
