//! The triangle tree: a static, balanced k-d tree over the triangles' sorted-side keys, held in
//! flat arrays so that a database file holds it as it is in memory and loads it without a
//! rebuild (kiddo's tree took 0.3-1.1 s to build for the 5 degree database, and its stored
//! form cannot be checked before its unchecked leaf reads trust it).
//!
//! Layout. `n` keys are split at their median (`lo + (hi - lo) / 2`, the lower half gets the
//! smaller count) along the axis of widest spread, recursively, to `depth` levels: the
//! smallest depth at which every leaf holds at most [`LEAF`] keys. So the node ranges follow
//! from `n` alone; only the split values and axes are stored, node `i`'s children at `2i + 1`
//! and `2i + 2` (Eytzinger order). Keys below a split's position are `<=` its value, keys at or
//! above it `>=`. Every index in the arrays is checked when a file is read
//! ([`TriangleTree::from_parts`]); a query then only does bounds-checked safe indexing.

use std::ops::ControlFlow;

/// Most keys in one leaf.
pub(crate) const LEAF: usize = 32;

/// The deepest tree: `2^MAX_DEPTH` leaves hold more keys than a `u32` counts.
const MAX_DEPTH: u32 = 31;

/// One box query's bounds and work meter.
struct Walk<'a> {
    low: [f32; 3],
    high: [f32; 3],
    examined: &'a mut u64,
}

/// The static k-d tree of the triangle keys.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TriangleTree {
    /// Split value of internal node `i`.
    pub(crate) splits: Vec<f32>,
    /// Split axis (0, 1, 2) of internal node `i`.
    pub(crate) axes: Vec<u8>,
    /// The keys in leaf order.
    pub(crate) keys: Vec<[f32; 3]>,
    /// The triangle id of each key.
    pub(crate) items: Vec<u32>,
}

/// The depth of the tree of `n` keys: the smallest `d` with `ceil(n / 2^d) <= LEAF`.
pub(crate) fn depth_for(n: usize) -> u32 {
    let mut depth = 0;
    while depth < MAX_DEPTH && n.div_ceil(1usize << depth) > LEAF {
        depth += 1;
    }
    depth
}

/// Internal nodes of a tree of `n` keys.
pub(crate) fn node_count(n: usize) -> usize {
    (1usize << depth_for(n)) - 1
}

impl TriangleTree {
    /// The tree of `keys`, the key of triangle `i` at index `i`. Deterministic: ties are
    /// broken by triangle id.
    pub(crate) fn build(keys: &[[f32; 3]]) -> Self {
        let n = keys.len();
        let nodes = node_count(n);
        let mut tree = Self {
            splits: vec![0.0; nodes],
            axes: vec![0; nodes],
            keys: Vec::new(),
            items: (0..n as u32).collect(),
        };
        let depth = depth_for(n);
        let mut stack = vec![(0usize, 0usize, n, 0u32)];
        while let Some((node, lo, hi, level)) = stack.pop() {
            if level == depth {
                continue;
            }
            let items = &mut tree.items[lo..hi];
            let axis = widest_axis(keys, items);
            let mid = (hi - lo) / 2;
            if !items.is_empty() {
                let by_axis = |a: &u32, b: &u32| {
                    keys[*a as usize][axis]
                        .total_cmp(&keys[*b as usize][axis])
                        .then(a.cmp(b))
                };
                items.select_nth_unstable_by(mid.min(items.len() - 1), by_axis);
                tree.splits[node] = items
                    .get(mid)
                    .map_or(f32::INFINITY, |&i| keys[i as usize][axis]);
            }
            tree.axes[node] = axis as u8;
            stack.push((2 * node + 1, lo, lo + mid, level + 1));
            stack.push((2 * node + 2, lo + mid, hi, level + 1));
        }
        tree.keys = tree.items.iter().map(|&i| keys[i as usize]).collect();
        tree
    }

    /// The tree from its stored arrays, every index checked: `Err` names the first array that
    /// is inconsistent (wrong length, an axis above 2, an item not below `triangles`).
    pub(crate) fn from_parts(
        splits: Vec<f32>,
        axes: Vec<u8>,
        keys: Vec<[f32; 3]>,
        items: Vec<u32>,
        triangles: usize,
    ) -> Result<Self, (&'static str, usize, &'static str)> {
        if keys.len() != items.len() || keys.len() != triangles {
            return Err(("tree.keys", keys.len(), "one key per triangle"));
        }
        let nodes = node_count(keys.len());
        if splits.len() != nodes || axes.len() != nodes {
            return Err((
                "tree.splits",
                splits.len(),
                "the node count of the key count",
            ));
        }
        if let Some(i) = axes.iter().position(|&a| a > 2) {
            return Err(("tree.axes", i, "an axis 0, 1 or 2"));
        }
        if let Some(i) = items.iter().position(|&t| t as usize >= triangles) {
            return Err(("tree.items", i, "a triangle id below the triangle count"));
        }
        Ok(Self {
            splits,
            axes,
            keys,
            items,
        })
    }

    /// Calls `visit` with the item of every key within `radius` of `query` on every axis
    /// (inclusive). Visits leaves left to right.
    #[cfg(test)]
    pub(crate) fn visit_within(&self, query: [f32; 3], radius: f32, visit: &mut impl FnMut(u32)) {
        let _ = self.visit_within_until(query, radius, &mut 0, &mut |item| {
            visit(item);
            ControlFlow::Continue(())
        });
    }

    /// [`Self::visit_within`] until `visit` breaks: the walk stops there (so that a query
    /// over most of the keys costs what its first items cost). Returns whether it broke.
    /// `examined` counts the keys compared against the box (the walk's cost).
    pub(crate) fn visit_within_until(
        &self,
        query: [f32; 3],
        radius: f32,
        examined: &mut u64,
        visit: &mut impl FnMut(u32) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        let low = [query[0] - radius, query[1] - radius, query[2] - radius];
        let high = [query[0] + radius, query[1] + radius, query[2] + radius];
        let mut walk = Walk {
            low,
            high,
            examined,
        };
        self.visit_node(0, 0, self.keys.len(), &mut walk, visit)
    }

    fn visit_node(
        &self,
        node: usize,
        lo: usize,
        hi: usize,
        walk: &mut Walk<'_>,
        visit: &mut impl FnMut(u32) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        if let (Some(&split), Some(&axis)) = (self.splits.get(node), self.axes.get(node)) {
            let axis = usize::from(axis);
            let mid = lo + (hi - lo) / 2;
            if walk.low[axis] <= split {
                self.visit_node(2 * node + 1, lo, mid, walk, visit)?;
            }
            if walk.high[axis] >= split {
                self.visit_node(2 * node + 2, mid, hi, walk, visit)?;
            }
            return ControlFlow::Continue(());
        }
        for (key, &item) in self.keys[lo..hi].iter().zip(&self.items[lo..hi]) {
            *walk.examined += 1;
            if (0..3).all(|d| key[d] >= walk.low[d] && key[d] <= walk.high[d]) {
                visit(item)?;
            }
        }
        ControlFlow::Continue(())
    }

    /// Heap bytes held.
    pub(crate) fn heap_bytes(&self) -> usize {
        self.splits.capacity() * 4
            + self.axes.capacity()
            + self.keys.capacity() * 12
            + self.items.capacity() * 4
    }
}

/// The axis along which the keys of `items` spread widest (the lowest on a tie).
fn widest_axis(keys: &[[f32; 3]], items: &[u32]) -> usize {
    let mut min = [f32::INFINITY; 3];
    let mut max = [f32::NEG_INFINITY; 3];
    for &i in items {
        let k = keys[i as usize];
        for d in 0..3 {
            min[d] = min[d].min(k[d]);
            max[d] = max[d].max(k[d]);
        }
    }
    let spread = |d: usize| max[d] - min[d];
    let mut best = 0;
    for d in 1..3 {
        if spread(d) > spread(best) {
            best = d;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn box_queries_equal_brute_force_at_every_size() {
        // Sizes around the leaf size and its powers of two, where the layout changes shape.
        for n in [0usize, 1, 2, 31, 32, 33, 64, 65, 1000, 4097] {
            let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
            // Coarse values so that ties (and keys exactly on a split) occur.
            let keys: Vec<[f32; 3]> = (0..n)
                .map(|_| std::array::from_fn(|_| f32::from(rng.random_range(0u8..20)) / 4.0))
                .collect();
            let tree = TriangleTree::build(&keys);
            assert_eq!(tree.splits.len(), node_count(n));
            let mut sorted_items = tree.items.clone();
            sorted_items.sort_unstable();
            assert_eq!(sorted_items, (0..n as u32).collect::<Vec<_>>(), "n = {n}");
            for _ in 0..50 {
                let q: [f32; 3] = std::array::from_fn(|_| rng.random_range(0.0..5.0));
                let r = rng.random_range(0.0..1.5);
                let mut found = Vec::new();
                tree.visit_within(q, r, &mut |i| found.push(i));
                found.sort_unstable();
                let brute: Vec<u32> = (0..n as u32)
                    .filter(|&i| (0..3).all(|d| (keys[i as usize][d] - q[d]).abs() <= r))
                    .collect();
                // Exact: the same f32 comparisons (q - r <= k <= q + r) on both sides, up to
                // the rounding of q +- r, which the coarse keys (multiples of 1/4) and random
                // q keep away from every key except with probability ~1e-7.
                assert_eq!(found, brute, "n = {n}, q = {q:?}, r = {r}");
            }
            // A query on each key itself, radius 0, finds it: the box's edge is then exactly
            // on the key, and with the coarse keys often exactly on a split (a key equal to its
            // split lies on either side; the query must visit both).
            for (i, k) in keys.iter().enumerate() {
                let mut found = Vec::new();
                tree.visit_within(*k, 0.0, &mut |j| found.push(j));
                assert!(found.contains(&(i as u32)), "n = {n}, key {i}");
            }
            assert_eq!(
                TriangleTree::from_parts(
                    tree.splits.clone(),
                    tree.axes.clone(),
                    tree.keys.clone(),
                    tree.items.clone(),
                    n
                )
                .as_ref(),
                Ok(&tree)
            );
        }
    }

    #[test]
    fn depth_keeps_leaves_at_most_leaf_keys() {
        for n in [0usize, 1, 32, 33, 64, 65, 1_583_970] {
            let d = depth_for(n);
            assert!(n.div_ceil(1 << d) <= LEAF, "n = {n}");
            assert!(
                d == 0 || n.div_ceil(1 << (d - 1)) > LEAF,
                "n = {n}: not the smallest"
            );
        }
    }

    #[test]
    fn inconsistent_parts_are_refused() {
        let keys = vec![[0.0f32; 3]; 40];
        let tree = TriangleTree::build(&keys);
        let parts = || {
            (
                tree.splits.clone(),
                tree.axes.clone(),
                tree.keys.clone(),
                tree.items.clone(),
            )
        };
        let (s, mut a, k, i) = parts();
        a[0] = 3;
        assert_eq!(
            TriangleTree::from_parts(s, a, k, i, 40).unwrap_err().0,
            "tree.axes"
        );
        let (s, a, k, mut i) = parts();
        i[5] = 40;
        assert_eq!(
            TriangleTree::from_parts(s, a, k, i, 40).unwrap_err().0,
            "tree.items"
        );
        let (mut s, a, k, i) = parts();
        s.pop();
        assert_eq!(
            TriangleTree::from_parts(s, a, k, i, 40).unwrap_err().0,
            "tree.splits"
        );
        let (s, a, k, i) = parts();
        assert_eq!(
            TriangleTree::from_parts(s, a, k, i, 41).unwrap_err().0,
            "tree.keys"
        );
    }
}
