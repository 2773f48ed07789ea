//! The chain's workspace at one configuration, as Pinocchio's `Data` is to its `Model`: the
//! joint frames in their parents' and in the base, and the tip frame, filled once per step
//! ([`Chain::update`]) and read by the algorithms that need them (FK, J, J̇q̇, RNEA, CRBA, the
//! tool regressor), so that none recomputes a placement another has made.
use super::Chain;
use crate::spatial::Placement;
use crate::Real;
use nalgebra::SVector;

/// The placements of a chain at one q.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainData<T: Real, const N: usize> {
    /// ᵖMᵢ(qᵢ): each joint frame in its parent's.
    pub local: [Placement<T>; N],
    /// ⁰Mᵢ: each joint frame in the base.
    pub world: [Placement<T>; N],
    /// The tip frame in the base.
    pub tip: Placement<T>,
}

impl<T: Real, const N: usize> Default for ChainData<T, N> {
    fn default() -> Self {
        Self {
            local: [Placement::identity(); N],
            world: [Placement::identity(); N],
            tip: Placement::identity(),
        }
    }
}

impl<T: Real, const N: usize> Chain<T, N> {
    /// Fills `data` at `q`: the local placements, then the world ones, then the tip.
    #[inline]
    pub fn update(&self, data: &mut ChainData<T, N>, q: &SVector<T, N>) {
        *data = self.data_at(q);
    }

    /// A workspace filled at `q` ([`Chain::update`]), built in place (no placement is written
    /// twice).
    #[inline]
    pub fn data_at(&self, q: &SVector<T, N>) -> ChainData<T, N> {
        let local = self.local_placements(q);
        let world = self.world_placements(&local);
        let tip = self.tip_placement(&world);
        ChainData { local, world, tip }
    }
}
