//! Many arenas stepped in parallel on a rayon pool. Each arena is independent, so results do not
//! depend on the number of threads.

use std::sync::Arc;

use rayon::prelude::*;

use crate::arena::Arena;
use crate::config::ArenaConfig;
use crate::error::ArenaError;
use crate::obs::Action;
use crate::robot::RobotModel;

/// A batch of arenas with its own thread pool.
#[derive(Debug)]
pub struct ArenaBatch {
    /// The arenas; arena `i` was seeded with `seeds[i]`.
    pub arenas: Vec<Arena>,
    /// Per-arena result of the last step.
    pub results: Vec<Result<(), ArenaError>>,
    pool: rayon::ThreadPool,
}

impl ArenaBatch {
    /// `seeds.len()` arenas sharing one config, stepped on `threads` threads (0 = all cores).
    pub fn new(cfg: &ArenaConfig, seeds: &[u64], threads: usize) -> Result<Self, ArenaError> {
        cfg.validate()?;
        let robot = Arc::new(RobotModel::load(&cfg.robot.name)?);
        let arenas = seeds
            .iter()
            .map(|&s| Arena::with_robot(cfg.clone(), robot.clone(), s))
            .collect::<Result<Vec<_>, _>>()?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| ArenaError::Config(format!("thread pool: {e}")))?;
        let results = arenas.iter().map(|_| Ok(())).collect();
        Ok(Self {
            arenas,
            results,
            pool,
        })
    }

    /// Threads in the pool.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Steps every arena with its pair of actions; per-arena errors land in `results`.
    pub fn step(&mut self, actions: &[[Action; 2]]) {
        let arenas = &mut self.arenas;
        let results = &mut self.results;
        self.pool.install(|| {
            arenas
                .par_iter_mut()
                .zip(actions.par_iter())
                .zip(results.par_iter_mut())
                .for_each(|((arena, act), res)| {
                    *res = arena.step(act).map(|_| ());
                });
        });
    }

    /// Steps every arena, computing its actions in parallel from the arena itself (a controller
    /// per arena and player), so policy work spreads over the cores too.
    pub fn step_with<C: Send>(
        &mut self,
        controllers: &mut [C],
        act: impl Fn(&mut C, &Arena) -> [Action; 2] + Sync,
    ) {
        let arenas = &mut self.arenas;
        let results = &mut self.results;
        self.pool.install(|| {
            arenas
                .par_iter_mut()
                .zip(controllers.par_iter_mut())
                .zip(results.par_iter_mut())
                .for_each(|((arena, c), res)| {
                    let a = act(c, arena);
                    *res = arena.step(&a).map(|_| ());
                });
        });
    }
}
