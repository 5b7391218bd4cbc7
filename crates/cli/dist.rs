//! `render` and `bench` as MPI jobs (`mpirun -n P gtubes render ...`, `srun gtubes ...`), in a
//! gtubes built with the feature `mpi`; the work itself is `gtubes-mpi`'s. A process that an
//! MPI launcher did not start (and that got no `--mpi-mode`) runs as always, without MPI.
//!
//! Errors: a rank that fails before the frame (a file it cannot read, a bad flag value) must
//! not leave the others waiting in a collective. Every rank passes one checkpoint, the
//! [`Cluster::agree`](gtubes_mpi::Cluster::agree) just before rendering, exactly once: with
//! `Ok` when it got there, with its error when it failed earlier; and one more at the end
//! ([`Dist::finish`]). All ranks then fail alike, rank 0 prints the lowest failed rank's
//! message once, and every rank exits with status 1.

use anyhow::Result;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::flags::{MpiCompositeArg, MpiModeArg};

static QUIET: AtomicBool = AtomicBool::new(false);

/// The error of an MPI run once rank 0 has printed it ([`Dist::finish`]): `main` exits with
/// status 1 and prints nothing more.
#[derive(Debug)]
#[cfg_attr(not(feature = "mpi"), allow(dead_code))]
pub struct Reported;

impl std::fmt::Display for Reported {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("reported by rank 0")
    }
}

impl std::error::Error for Reported {}

/// True on the MPI ranks other than 0: they print no notes and no errors (rank 0 does, once).
pub fn quiet() -> bool {
    QUIET.load(Ordering::Relaxed)
}

/// The job size an MPI launcher gave this process (Open MPI, MPICH/Hydra or Slurm's PMI, PMIx),
/// `None` when none started it.
fn launched() -> Option<usize> {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE"]
        .iter()
        .find_map(|v| std::env::var(v).ok()?.parse().ok())
        .or_else(|| std::env::var_os("PMIX_RANK").map(|_| 1))
}

#[cfg(feature = "mpi")]
pub use with::{Brick, Dist, FileBrick};
#[cfg(not(feature = "mpi"))]
pub use without::Dist;

#[cfg(not(feature = "mpi"))]
mod without {
    use super::*;

    /// No MPI in this build: there is never one.
    pub enum Dist {}

    impl Dist {
        /// `None`, or an error where MPI was asked for.
        pub fn start(mode: Option<MpiModeArg>, _: MpiCompositeArg) -> Result<Option<Dist>> {
            if mode.is_some() {
                anyhow::bail!(
                    "--mpi-mode needs a gtubes built with MPI: cargo build --release --features \
                     mpi (see the README's section MPI)"
                );
            }
            if let Some(n @ 2..) = launched() {
                anyhow::bail!(
                    "this gtubes was built without MPI, so the {n} processes of this MPI job \
                     would each render the whole image and write the same files: build it with \
                     --features mpi (see the README's section MPI)"
                );
            }
            Ok(None)
        }

        pub fn finish(_: Option<&Dist>, r: Result<()>) -> Result<()> {
            r
        }

        pub fn is_root(&self) -> bool {
            match *self {}
        }

        pub fn is_data(&self) -> bool {
            match *self {}
        }

        pub fn draw_image<S: gtubes_render::Traceable>(
            &self,
            _: &S,
            _: &gtubes_render::Camera,
            _: &gtubes_render::RenderSettings,
        ) -> Result<gtubes_render::Frame> {
            match *self {}
        }

        pub fn draw_data(
            &self,
            _: &gtubes_request::Request,
            _: &gtubes_tubes::TubeSet,
            _: &gtubes_render::Camera,
            _: &gtubes_render::RenderSettings,
            _: &[&str],
        ) -> Result<gtubes_render::Frame> {
            match *self {}
        }

        pub fn draw_data_file(
            &self,
            _: &gtubes_request::Request,
            _: gtubes_request::prebuilt::PrebuiltFile,
            _: &gtubes_render::Camera,
            _: &gtubes_render::RenderSettings,
            _: &[&str],
        ) -> Result<gtubes_render::Frame> {
            match *self {}
        }

        pub fn draw_data_index(
            &self,
            _: &gtubes_request::Request,
            _: &gtubes_formats::NativeIndex,
            _: &gtubes_render::Camera,
            _: &gtubes_render::RenderSettings,
            _: &[&str],
        ) -> Result<gtubes_render::Frame> {
            match *self {}
        }

        pub fn bench(
            &self,
            _: &crate::flags::BenchArgs,
            _: &gtubes_request::Request,
            _: &gtubes_request::Loaded,
            _: usize,
        ) -> Result<()> {
            match *self {}
        }

        pub fn bench_prebuilt(
            &self,
            _: &crate::flags::BenchArgs,
            _: &gtubes_request::Request,
            _: gtubes_request::prebuilt::Prebuilt,
            _: f64,
            _: usize,
        ) -> Result<()> {
            match *self {}
        }
    }
}

#[cfg(feature = "mpi")]
mod with {
    use super::*;
    use gtubes_render::{Buffers, Camera, Frame, RenderSettings, Traceable};

    /// This process's place in the MPI job and the mode it renders in.
    pub struct Dist {
        cluster: gtubes_mpi::Cluster,
        mode: MpiModeArg,
        compositing: gtubes_mpi::Compositing,
        /// Set once this rank has been through the checkpoint.
        passed: AtomicBool,
    }

    impl Dist {
        /// Starts MPI when a launcher started this process or `--mpi-mode` was given (a
        /// single process is then a job of one rank).
        pub fn start(mode: Option<MpiModeArg>, composite: MpiCompositeArg) -> Result<Option<Dist>> {
            if mode.is_none() && launched().is_none() {
                return Ok(None);
            }
            let cluster = gtubes_mpi::Cluster::start()?;
            QUIET.store(cluster.rank() != 0, Ordering::Relaxed);
            Ok(Some(Dist {
                cluster,
                mode: mode.unwrap_or(MpiModeArg::Image),
                compositing: match composite {
                    MpiCompositeArg::Direct => gtubes_mpi::Compositing::DirectSend,
                    MpiCompositeArg::Gather => gtubes_mpi::Compositing::Gather,
                },
                passed: AtomicBool::new(false),
            }))
        }

        /// Ends the job's run on this rank with `r`. Every rank calls it once: it passes the
        /// checkpoint with `r`'s error if this rank failed before it, then the ranks learn
        /// whether any failed (rank 0 may fail alone, writing the outputs). If one did, rank
        /// 0 prints the lowest failed rank's message, the ranks wait for that (a rank that
        /// exits non-zero makes `mpirun` kill the others), and every rank returns
        /// [`Reported`].
        pub fn finish(d: Option<&Dist>, r: Result<()>) -> Result<()> {
            let Some(d) = d else { return r };
            let status = r.as_ref().map(|_| ()).map_err(|e| format!("{e:#}"));
            if !d.passed.swap(true, Ordering::Relaxed) {
                let _ = d.cluster.agree(status.clone());
            }
            match d.cluster.agree(status) {
                Ok(()) => Ok(()),
                Err(f) => {
                    if d.is_root() {
                        let size = d.cluster.size();
                        if f.rank == 0 || size == 1 {
                            eprintln!("gtubes: error: {}", f.message);
                        } else {
                            eprintln!("gtubes: error: rank {} of {size}: {}", f.rank, f.message);
                        }
                    }
                    d.cluster.barrier();
                    Err(anyhow::Error::new(Reported))
                }
            }
        }

        /// Passes the checkpoint: `Ok` when every rank got here, else the failed rank's error
        /// (printed by [`Dist::finish`], as "rank K of P: ...").
        pub fn checkpoint(&self) -> Result<()> {
            self.passed.store(true, Ordering::Relaxed);
            self.cluster.agree(Ok(())).map_err(|f| {
                let size = self.cluster.size();
                anyhow::anyhow!("rank {} of {size}: {}", f.rank, f.message)
            })
        }

        pub fn is_root(&self) -> bool {
            self.cluster.is_root()
        }

        pub fn is_data(&self) -> bool {
            self.mode == MpiModeArg::Data
        }

        pub fn cluster(&self) -> &gtubes_mpi::Cluster {
            &self.cluster
        }

        /// How data mode composites (`--mpi-composite`).
        pub fn compositing(&self) -> gtubes_mpi::Compositing {
            self.compositing
        }

        /// Image-parallel render of `scene` (the whole scene): the frame at rank 0, an empty
        /// one elsewhere.
        pub fn draw_image<S: Traceable>(
            &self,
            scene: &S,
            cam: &Camera,
            settings: &RenderSettings,
        ) -> Result<Frame> {
            refuse_time_limit(settings)?;
            self.checkpoint()?;
            let mut buffers = Buffers::default();
            let (frame, _) =
                gtubes_mpi::render_image(&self.cluster, scene, cam, settings, &mut buffers)?;
            let root = frame.is_some();
            Ok(if root {
                buffers.into_frame()
            } else {
                Frame::default()
            })
        }

        /// Data-parallel render of `tubes` (loaded whole; this rank keeps its brick): the
        /// frame at rank 0, an empty one elsewhere. `extras`: the flags given that data mode
        /// cannot honour (refused).
        pub fn draw_data(
            &self,
            req: &gtubes_request::Request,
            tubes: &gtubes_tubes::TubeSet,
            cam: &Camera,
            settings: &RenderSettings,
            extras: &[&str],
        ) -> Result<Frame> {
            refuse_data_extras(req, extras)?;
            let brick = Brick::new(&self.cluster, tubes, settings, cam)?;
            let scene = brick.clipped();
            settings.check(&scene)?;
            self.checkpoint()?;
            self.render_brick(&scene, cam, settings)
        }

        /// Data-parallel render of a `.gtscene` (either layout) that this rank reads its part
        /// of ([`Brick::from_file`]): the frame at rank 0, an empty one elsewhere.
        pub fn draw_data_file(
            &self,
            req: &gtubes_request::Request,
            file: gtubes_request::prebuilt::PrebuiltFile,
            cam: &Camera,
            settings: &RenderSettings,
            extras: &[&str],
        ) -> Result<Frame> {
            refuse_data_extras(req, extras)?;
            match Brick::from_file(&self.cluster, file.file, settings, cam)? {
                FileBrick::Part(b) => self.render_file_brick(b, cam, settings),
                FileBrick::Compact(b) => self.render_file_brick(b, cam, settings),
            }
        }

        /// Data-parallel render of a `.gtubes` file with a brick index that this rank reads
        /// its part of ([`Brick::from_index`]): the frame at rank 0, an empty one elsewhere.
        pub fn draw_data_index(
            &self,
            req: &gtubes_request::Request,
            ix: &gtubes_formats::NativeIndex,
            cam: &Camera,
            settings: &RenderSettings,
            extras: &[&str],
        ) -> Result<Frame> {
            refuse_data_extras(req, extras)?;
            let brick = Brick::from_index(&self.cluster, ix, settings, cam)?;
            self.render_file_brick(brick, cam, settings)
        }

        fn render_file_brick<S: Traceable>(
            &self,
            brick: Brick<S>,
            cam: &Camera,
            settings: &RenderSettings,
        ) -> Result<Frame> {
            let brick = self.checkpoint_brick(brick)?;
            let scene = brick.clipped();
            settings.check(&scene)?;
            self.render_brick(&scene, cam, settings)
        }

        /// The data-parallel frame of this rank's clipped brick, composited: the frame at
        /// rank 0, an empty one elsewhere.
        fn render_brick<S: Traceable>(
            &self,
            scene: &gtubes_mpi::Clipped<'_, S>,
            cam: &Camera,
            settings: &RenderSettings,
        ) -> Result<Frame> {
            let mut buffers = Buffers::default();
            let (frame, _) = gtubes_mpi::render_data(
                &self.cluster,
                scene,
                cam,
                settings,
                self.compositing,
                &mut buffers,
            )?;
            Ok(if frame.is_some() {
                buffers.into_frame()
            } else {
                Frame::default()
            })
        }

        /// The checkpoint for a brick read from a scene file: the ranks learn whether any
        /// kept point is transparent (the whole scene's flag; every rank alike, so all fail
        /// together).
        pub fn checkpoint_brick<S>(&self, mut brick: Brick<S>) -> Result<Brick<S>> {
            self.passed.store(true, Ordering::Relaxed);
            let all = self
                .cluster
                .agree_with(Ok(()), vec![u8::from(brick.transparent)])
                .map_err(|f| {
                    let size = self.cluster.size();
                    anyhow::anyhow!("rank {} of {size}: {}", f.rank, f.message)
                })?;
            brick.transparent = all.iter().any(|b| b.first() == Some(&1));
            Ok(brick)
        }

        pub fn bench(
            &self,
            a: &crate::flags::BenchArgs,
            req: &gtubes_request::Request,
            input: &gtubes_request::Loaded,
            threads: usize,
        ) -> Result<()> {
            crate::cmd::bench_mpi::run(self, a, req, input, threads)
        }

        /// Image-mode bench of a mapped `.gtscene` (every rank maps the whole file).
        pub fn bench_prebuilt(
            &self,
            a: &crate::flags::BenchArgs,
            req: &gtubes_request::Request,
            p: gtubes_request::prebuilt::Prebuilt,
            load_s: f64,
            threads: usize,
        ) -> Result<()> {
            crate::cmd::bench_mpi::run_prebuilt(self, a, req, p, load_s, threads)
        }
    }

    /// `--time-limit` would stop each rank on its own clock (different samples per band).
    /// What data mode cannot render: the flags in `extras` (given for another mode's
    /// features), context meshes and clips.
    fn refuse_data_extras(req: &gtubes_request::Request, extras: &[&str]) -> Result<()> {
        if let Some(flag) = extras.first() {
            anyhow::bail!("--mpi-mode data renders tubes alone: not with {flag}");
        }
        if !req.context.is_empty() {
            anyhow::bail!("--mpi-mode data renders tubes alone: no context meshes or clips");
        }
        Ok(())
    }

    pub fn refuse_time_limit(settings: &RenderSettings) -> Result<()> {
        if settings.time_limit.is_some() {
            anyhow::bail!(
                "--time-limit stops each MPI rank on its own clock, so the bands would hold \
                 different numbers of samples: give --spp alone under MPI"
            );
        }
        Ok(())
    }

    /// This rank's part of a data-parallel scene: the primitives of its brick plus the ghosts
    /// (or, at one rank, the whole scene).
    pub struct Brick<S = gtubes_scene::Scene> {
        pub scene: S,
        pub brick: gtubes_math::Aabb,
        pub bounds: gtubes_math::Aabb,
        pub materials: u32,
        pub transparent: bool,
        /// Secondary rays trace the ghosts unclipped (scivis).
        pub secondary: bool,
        /// Bytes of the scene file's pages this rank read (0: built from a tube set).
        pub touched_bytes: u64,
        /// What the scene holds.
        pub memory: gtubes_scene::MemoryReport,
    }

    /// A brick read from a scene file: its part copied into an `f32` scene, or, in a job of
    /// one rank, the whole compact scene as mapped (an `f32` file's whole scene is a
    /// [`FileBrick::Part`] too, mapped as well).
    pub enum FileBrick {
        Part(Brick),
        Compact(Brick<gtubes_scene::CompactScene>),
    }

    impl Brick {
        /// Splits `tubes` into one brick per rank and builds this rank's, after checking that
        /// data mode renders `settings`: the links of the brick, the ghosts across its faces
        /// and those that the secondary rays of `settings` seen by `cam` can meet.
        pub fn new(
            cluster: &gtubes_mpi::Cluster,
            tubes: &gtubes_tubes::TubeSet,
            settings: &RenderSettings,
            cam: &Camera,
        ) -> Result<Brick> {
            gtubes_mpi::data_mode_support(settings).map_err(anyhow::Error::msg)?;
            if cluster.is_root() && cluster.size() > 1 {
                eprintln!(
                    "gtubes: note: --mpi-mode data from a tube file without a brick index (not \
                     a .gtubes of 1.1, or one of under 1024 points), or with flags that change \
                     the tubes from the whole set (style rules such as --color-by or \
                     --radius-by, --sample, selections, --min-pixel-width, a scene file's \
                     transforms): every rank read the whole input and keeps its brick; for \
                     ranks that read only their part, convert it (gtubes convert INPUT \
                     X.gtubes writes the index) or build a .gtscene once (gtubes build INPUT -o \
                     X.gtscene), and render that"
                );
            }
            let bricks = gtubes_mpi::Bricks::split(tubes, cluster.size());
            let reach = gtubes_mpi::secondary_reach(settings, cam, bricks.scene_bounds());
            let prims = bricks.ghosts_reaching(tubes, cluster.rank(), &reach);
            let scene = gtubes_scene::Scene::build_subset(tubes, &prims, &Default::default());
            let materials = tubes
                .material()
                .iter()
                .max()
                .map_or(1, |&m| u32::from(m) + 1);
            Ok(Brick {
                memory: scene.memory(),
                scene,
                brick: bricks.brick(cluster.rank()),
                bounds: bricks.scene_bounds(),
                materials,
                transparent: gtubes_mpi::set_is_transparent(tubes),
                secondary: !reach.is_empty(),
                touched_bytes: 0,
            })
        }

        /// This rank's brick of a `.gtscene` of either layout, read from the file alone: the
        /// bricks from the top of its tree (every rank the same), then the links its brick
        /// and ghosts keep through a walk of the tree (`gtubes_scene::PartFile::part`). A job
        /// of one rank keeps everything: it maps the whole scene as one process does, no copy.
        /// `transparent` is this rank's points' flag until [`Dist::checkpoint_brick`] makes
        /// it the scene's.
        pub fn from_file(
            cluster: &gtubes_mpi::Cluster,
            file: gtubes_scene::PartFile,
            settings: &RenderSettings,
            cam: &Camera,
        ) -> Result<FileBrick> {
            use gtubes_scene::PartFile;
            gtubes_mpi::data_mode_support(settings).map_err(anyhow::Error::msg)?;
            let parts = cluster.size();
            let top = file.top(gtubes_mpi::Bricks::top_size(file.points(), parts))?;
            let bricks = gtubes_mpi::Bricks::split_weighted(&top, file.bounds(), parts);
            let reach = gtubes_mpi::secondary_reach(settings, cam, bricks.scene_bounds());
            let materials = file.material_count();
            let brick = |memory, touched_bytes, transparent| Brick {
                scene: (),
                brick: bricks.brick(cluster.rank()),
                bounds: bricks.scene_bounds(),
                materials,
                transparent,
                secondary: !reach.is_empty(),
                touched_bytes,
                memory,
            };
            if parts == 1 {
                // One rank keeps everything: map the file as one process does (no copy).
                return Ok(match file {
                    PartFile::F32(f) => {
                        let scene = f.whole()?;
                        let b = brick(scene.memory(), f.whole_checked_bytes(), false);
                        FileBrick::Part(b.with(scene.has_transparency(), scene))
                    }
                    PartFile::Compact(f) => {
                        let touched = f.checked_bytes();
                        let (scene, _) = f.into_scene();
                        let b = brick(scene.memory(), touched, false);
                        FileBrick::Compact(b.with(scene.has_transparency(), scene))
                    }
                });
            }
            let keep = bricks.keep(cluster.rank(), &reach);
            let part = file.part(|b| keep.node(b), |l| keep.link(l), &Default::default())?;
            let b = brick(part.scene.memory(), part.touched_bytes, part.transparent);
            Ok(FileBrick::Part(b.with(part.transparent, part.scene)))
        }
    }

    impl Brick {
        /// This rank's brick of a `.gtubes` file read through its brick index: the bricks by
        /// k-d splits of the chunks' box centres weighted by their point counts (every rank
        /// the same, from the index alone), then the chunks whose box this rank's widened
        /// brick and ghosts need, read and checked, of which the links they keep
        /// ([`gtubes_mpi::Keep::link`], the test [`Brick::new`] applies to the whole set)
        /// become a tube set of its own (the kept points, then their predecessors).
        pub fn from_index(
            cluster: &gtubes_mpi::Cluster,
            ix: &gtubes_formats::NativeIndex,
            settings: &RenderSettings,
            cam: &Camera,
        ) -> Result<Brick> {
            gtubes_mpi::data_mode_support(settings).map_err(anyhow::Error::msg)?;
            let top: Vec<gtubes_scene::TopNode> = ix
                .chunks()
                .map(|(bounds, count)| gtubes_scene::TopNode { bounds, count })
                .collect();
            let bricks = gtubes_mpi::Bricks::split_weighted(&top, ix.bounds(), cluster.size());
            let reach = gtubes_mpi::secondary_reach(settings, cam, bricks.scene_bounds());
            let keep = bricks.keep(cluster.rank(), &reach);
            let part = ix.part(|b| keep.node(b), |l| keep.link(l))?;
            let tube_err = |e: gtubes_tubes::TubeError| {
                anyhow::anyhow!("{}: the part read by this rank: {e}", ix.name())
            };
            let mut tubes =
                gtubes_tubes::TubeSet::from_indices(part.spheres, part.parent).map_err(tube_err)?;
            if !part.colors.is_empty() {
                tubes = tubes.with_colors(part.colors).map_err(tube_err)?;
            }
            let prims: Vec<u32> = (0..part.kept as u32).collect();
            let scene = gtubes_scene::Scene::build_subset(&tubes, &prims, &Default::default());
            Ok(Brick {
                memory: scene.memory(),
                scene,
                brick: bricks.brick(cluster.rank()),
                bounds: bricks.scene_bounds(),
                materials: 1,
                transparent: false,
                secondary: !reach.is_empty(),
                touched_bytes: part.touched_bytes,
            })
        }
    }

    impl Brick<()> {
        /// This brick holding `scene`, whose points' transparency flag is `transparent`.
        fn with<S>(self, transparent: bool, scene: S) -> Brick<S> {
            Brick {
                scene,
                brick: self.brick,
                bounds: self.bounds,
                materials: self.materials,
                transparent,
                secondary: self.secondary,
                touched_bytes: self.touched_bytes,
                memory: self.memory,
            }
        }
    }

    impl<S: Traceable> Brick<S> {
        pub fn clipped(&self) -> gtubes_mpi::Clipped<'_, S> {
            let c = gtubes_mpi::Clipped::new(
                &self.scene,
                self.brick,
                self.bounds,
                self.materials,
                self.transparent,
            );
            if self.secondary {
                c.with_unclipped_secondary_rays()
            } else {
                c
            }
        }
    }
}
