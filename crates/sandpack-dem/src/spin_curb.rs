//! The thesis's spin-curbing factor (CRF; physics.md §6.1). Pending.
