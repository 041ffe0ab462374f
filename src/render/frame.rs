//! Drawing one frame and reading it back: the camera in hand's view (the whole image, or
//! only some rectangles of it) and outside views with meshes.
//!
//! The camera view of the target alone needs no depth buffer: it is one draw of the plane on
//! the background. Redrawing only some rectangles draws, inside each rectangle (a scissor),
//! the background and then the plane with the same projection as a whole frame, so every
//! pixel there is the one a whole frame would have; only those rectangles are copied back.
//! On a CPU rasteriser the cost of a frame is nearly proportional to the pixels drawn, so
//! tracking a few dots this way costs a small part of a whole frame.

use super::gpu::{gpu_mesh, DrawUniform, GpuMesh, Renderer, TargetGpu, DRAW_STRIDE};
use super::pipelines::Kind;
use super::{projection_matrix, MeshDraw, RenderError};
use crate::camera::{Distortion, Intrinsics};
use crate::na::{Isometry3, Matrix4, Vector3};
use image::RgbaImage;
use std::sync::Arc;

/// Draw slot of the target's uniforms.
const SLOT_TARGET: u32 = 0;
/// Draw slot of the background fill (its colour is the clear colour).
const SLOT_FILL: u32 = 1;
/// First slot of the ground and meshes.
const SLOT_SCENE: u32 = 2;

/// A rectangle of pixels: columns `x .. x + width`, rows `y .. y + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelRect {
    /// First column.
    pub x: u32,
    /// First row.
    pub y: u32,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
}

impl PixelRect {
    /// The rectangle with inclusive corners (`x0`, `y0`) and (`x1`, `y1`); empty when
    /// `x1 < x0` or `y1 < y0`.
    pub fn from_corners(x0: u32, y0: u32, x1: u32, y1: u32) -> Self {
        Self {
            x: x0,
            y: y0,
            width: (x1 + 1).saturating_sub(x0),
            height: (y1 + 1).saturating_sub(y0),
        }
    }

    /// The part inside a `w` × `h` image; `None` when nothing is left.
    fn clip(&self, w: u32, h: u32) -> Option<Self> {
        let x1 = self.x.saturating_add(self.width).min(w);
        let y1 = self.y.saturating_add(self.height).min(h);
        (self.x < x1 && self.y < y1).then(|| Self {
            x: self.x,
            y: self.y,
            width: x1 - self.x,
            height: y1 - self.y,
        })
    }

    fn area(&self) -> u64 {
        self.width as u64 * self.height as u64
    }
}

/// One rectangle copied into the read-back buffer.
struct Copy {
    rect: PixelRect,
    offset: u64,
    bytes_per_row: u32,
}

/// Lay out the copies of `rects` one after the other in a buffer of `capacity` bytes (rows
/// padded to wgpu's alignment); `None` when they do not fit.
fn plan_copies(rects: &[PixelRect], capacity: u64) -> Option<(Vec<Copy>, u64)> {
    let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let mut offset = 0u64;
    let mut copies = Vec::with_capacity(rects.len());
    for &rect in rects {
        let bytes_per_row = (rect.width * 4).div_ceil(align) * align;
        copies.push(Copy {
            rect,
            offset,
            bytes_per_row,
        });
        offset += bytes_per_row as u64 * rect.height as u64;
    }
    (offset <= capacity).then_some((copies, offset))
}

fn mat_f32(m: &Matrix4<f64>) -> [f32; 16] {
    let mut out = [0f32; 16];
    for (o, v) in out.iter_mut().zip(m.as_slice()) {
        *o = *v as f32;
    }
    out
}

/// Fill the lens part of a target draw's uniforms: T_tc (target from camera), the
/// distortion, A and the image size, and the flag that turns the lens on in the shader.
fn lens_uniforms(u: &mut DrawUniform, intr: &Intrinsics, t_tc: &Isometry3<f64>, lens: &Distortion) {
    u.target_from_camera = mat_f32(&t_tc.to_homogeneous());
    u.lens = [lens.k1, lens.k2, lens.p1, lens.p2].map(|v| v as f32);
    u.intr = [intr.fx, intr.fy, intr.u0, intr.v0].map(|v| v as f32);
    u.intr2 = [intr.skew as f32, intr.width as f32, intr.height as f32, 1.0];
}

fn pose_finite(p: &Isometry3<f64>) -> bool {
    p.translation
        .vector
        .iter()
        .chain(p.rotation.coords.iter())
        .all(|v| v.is_finite())
}

impl Renderer {
    /// Render what a camera with intrinsics `intr` and optical-frame pose `t_wc` sees: the
    /// target, on the background colour (plus the ground plane when
    /// `RenderConfig::ground_in_camera`).
    pub fn render_camera(
        &mut self,
        intr: &Intrinsics,
        t_wc: &Isometry3<f64>,
    ) -> Result<RgbaImage, RenderError> {
        let mut image = RgbaImage::new(0, 0);
        self.render_camera_into(intr, t_wc, None, &mut image)?;
        Ok(image)
    }

    /// [`Renderer::render_camera`] into `image` (reallocated only when its size is not the
    /// camera's). With `regions`, only those rectangles are drawn and read back and the rest
    /// of `image` is left as it was; every pixel inside them is the one a whole frame gives.
    /// Regions are a saving, not a promise: the whole frame is drawn instead when the regions
    /// are empty, cover much of the image, or the view needs a depth buffer or MSAA (ground
    /// in the camera view, `samples` = 4). Returns true when only the regions were drawn.
    pub fn render_camera_into(
        &mut self,
        intr: &Intrinsics,
        t_wc: &Isometry3<f64>,
        regions: Option<&[PixelRect]>,
        image: &mut RgbaImage,
    ) -> Result<bool, RenderError> {
        let with_ground = self.config.ground_in_camera;
        if with_ground || self.config.samples != 1 {
            // Needs the depth buffer or MSAA: the depth-tested scene, whole.
            self.render_scene_into(intr, t_wc, &[], with_ground, self.lens, image)?;
            return Ok(false);
        }
        self.prepare(intr, t_wc, &[], false, self.lens)?;
        let (w, h) = (intr.width, intr.height);
        if image.dimensions() != (w, h) {
            *image = RgbaImage::new(w, h);
        }
        let clipped: Vec<PixelRect> = regions
            .map(|r| r.iter().filter_map(|r| r.clip(w, h)).collect())
            .unwrap_or_default();
        let area: u64 = clipped.iter().map(PixelRect::area).sum();
        let capacity = self.targets.readback.size();
        let partial = (!clipped.is_empty() && 2 * area <= w as u64 * h as u64)
            .then(|| plan_copies(&clipped, capacity))
            .flatten();
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("camera frame"),
            });
        let (copies, bytes) = match partial {
            Some(plan) => {
                self.encode_flat(&mut encoder, Some(&clipped))?;
                (plan.0, plan.1)
            }
            None => {
                self.encode_flat(&mut encoder, None)?;
                plan_copies(&[PixelRect::from_corners(0, 0, w - 1, h - 1)], capacity)
                    .ok_or_else(|| RenderError::Readback("read-back buffer too small".into()))?
            }
        };
        let drew_regions = copies.len() != 1 || copies[0].rect.area() != w as u64 * h as u64;
        self.copy_and_read(encoder, &copies, bytes, image)?;
        self.check_errors()?;
        Ok(drew_regions)
    }

    /// Render the target, the ground and `meshes` (Lambert shading with a head light) from a
    /// camera with intrinsics `intr` and optical-frame pose `t_wc` (see [`super::look_at`]).
    pub fn render_outside(
        &mut self,
        intr: &Intrinsics,
        t_wc: &Isometry3<f64>,
        meshes: &[MeshDraw<'_>],
    ) -> Result<RgbaImage, RenderError> {
        let mut image = RgbaImage::new(0, 0);
        self.render_scene_into(intr, t_wc, meshes, true, Distortion::default(), &mut image)?;
        Ok(image)
    }

    /// What the camera in hand sees with `meshes` (the arm's links) in front of it: the
    /// whole frame of [`Renderer::render_camera_into`], depth-tested against the meshes, so
    /// a mesh between the camera and the target covers it. The target is seen through the
    /// lens ([`Renderer::set_distortion`]), the meshes through the pinhole. Without meshes
    /// this is [`Renderer::render_camera_into`] of the whole frame.
    pub fn render_camera_among(
        &mut self,
        intr: &Intrinsics,
        t_wc: &Isometry3<f64>,
        meshes: &[MeshDraw<'_>],
        image: &mut RgbaImage,
    ) -> Result<(), RenderError> {
        if meshes.is_empty() {
            return self.render_camera_into(intr, t_wc, None, image).map(|_| ());
        }
        let with_ground = self.config.ground_in_camera;
        self.render_scene_into(intr, t_wc, meshes, with_ground, self.lens, image)
    }

    /// The near clipping distance, metres: nothing nearer the camera is drawn.
    pub fn near(&self) -> f64 {
        self.config.near
    }

    /// The depth-tested scene (target, ground when `with_ground`, `meshes`) drawn whole and
    /// read back into `image` (resized to the camera's).
    fn render_scene_into(
        &mut self,
        intr: &Intrinsics,
        t_wc: &Isometry3<f64>,
        meshes: &[MeshDraw<'_>],
        with_ground: bool,
        lens: Distortion,
        image: &mut RgbaImage,
    ) -> Result<(), RenderError> {
        self.prepare(intr, t_wc, meshes, with_ground, lens)?;
        let (w, h) = (intr.width, intr.height);
        if image.dimensions() != (w, h) {
            *image = RgbaImage::new(w, h);
        }
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("scene frame"),
            });
        self.encode_scene(&mut encoder, meshes, with_ground)?;
        let (copies, bytes) = plan_copies(
            &[PixelRect::from_corners(0, 0, w - 1, h - 1)],
            self.targets.readback.size(),
        )
        .ok_or_else(|| RenderError::Readback("read-back buffer too small".into()))?;
        self.copy_and_read(encoder, &copies, bytes, image)?;
        // Drop GPU meshes whose last user Arc is gone (only the cache holds them).
        self.meshes.retain(|_, (arc, _)| Arc::strong_count(arc) > 1);
        self.check_errors()
    }

    /// Check the inputs, size the render targets, upload new meshes and write the uniforms
    /// of one frame seen through `lens`.
    fn prepare(
        &mut self,
        intr: &Intrinsics,
        t_wc: &Isometry3<f64>,
        meshes: &[MeshDraw<'_>],
        with_ground: bool,
        lens: Distortion,
    ) -> Result<(), RenderError> {
        intr.validate()?;
        self.image_size_limit().check(intr.width, intr.height)?;
        if !pose_finite(t_wc) {
            return Err(RenderError::InvalidPose(format!(
                "camera pose not finite: {t_wc:?}"
            )));
        }
        if self.target.is_none() {
            return Err(RenderError::NoTarget);
        }
        if intr.width != self.targets.width || intr.height != self.targets.height {
            self.targets =
                Self::make_targets(&self.device, intr.width, intr.height, self.config.samples);
        }
        for m in meshes {
            if !pose_finite(&m.world_pose) || m.scale.iter().any(|s| !s.is_finite()) {
                return Err(RenderError::InvalidPose(
                    "mesh pose or scale not finite".into(),
                ));
            }
            let key = Arc::as_ptr(m.mesh) as usize;
            if !self.meshes.contains_key(&key) {
                let gpu = gpu_mesh(&self.device, m.mesh)?;
                self.meshes.insert(key, (m.mesh.clone(), gpu));
            }
        }
        self.write_uniforms(intr, t_wc, meshes, with_ground, lens);
        Ok(())
    }

    /// One uniform slot per draw: the target, the background fill, the ground, the meshes.
    /// The target's slot carries the lens (and T_tc, the ray-to-plane map) when it is not
    /// zero.
    fn write_uniforms(
        &mut self,
        intr: &Intrinsics,
        t_wc: &Isometry3<f64>,
        meshes: &[MeshDraw<'_>],
        with_ground: bool,
        lens: Distortion,
    ) {
        let proj = projection_matrix(intr, self.config.near, self.config.far);
        let view_proj = proj * t_wc.inverse().to_homogeneous();
        // Head light: from the camera along its optical axis (world direction towards camera).
        let light_dir = t_wc.rotation * -Vector3::z();
        let light = [
            light_dir.x as f32,
            light_dir.y as f32,
            light_dir.z as f32,
            self.config.ambient,
        ];
        let draw = |model: Matrix4<f64>, color: [f32; 4], light: [f32; 4]| {
            let m3 = model.fixed_slice::<3, 3>(0, 0).into_owned();
            let nm = m3.try_inverse().map(|i| i.transpose()).unwrap_or(m3);
            let mut nm4 = Matrix4::identity();
            nm4.fixed_slice_mut::<3, 3>(0, 0).copy_from(&nm);
            DrawUniform {
                mvp: mat_f32(&(view_proj * model)),
                model: mat_f32(&model),
                normal_mat: mat_f32(&nm4),
                color,
                light,
                target_from_camera: mat_f32(&Matrix4::identity()),
                lens: [0.0; 4],
                intr: [0.0; 4],
                intr2: [0.0; 4],
            }
        };
        let pose = self
            .target
            .as_ref()
            .map(|t| t.target.pose)
            .unwrap_or_default();
        let bc = self.config.target_back_color;
        self.scratch.clear();
        let mut target_draw = draw(pose.to_homogeneous(), [bc[0], bc[1], bc[2], 1.0], light);
        self.lens_drawn = !lens.is_zero();
        if self.lens_drawn {
            lens_uniforms(&mut target_draw, intr, &(pose.inverse() * t_wc), &lens);
        }
        self.scratch.push(target_draw);
        self.scratch
            .push(draw(Matrix4::identity(), self.config.background, light));
        if let (Some(g), Some(_), true) = (&self.config.ground, &self.ground, with_ground) {
            self.scratch
                .push(draw(Matrix4::identity(), g.color, [0.0, 0.0, 1.0, 1.0]));
        }
        for m in meshes {
            let s = Matrix4::new_nonuniform_scaling(&Vector3::from(m.scale));
            self.scratch
                .push(draw(m.world_pose.to_homogeneous() * s, m.color, light));
        }
        let needed = self.scratch.len() as u64;
        self.ensure_uniform_slots(needed);
        self.uniform_bytes.clear();
        self.uniform_bytes
            .resize((needed * DRAW_STRIDE) as usize, 0);
        for (i, u) in self.scratch.iter().enumerate() {
            let off = i * DRAW_STRIDE as usize;
            self.uniform_bytes[off..off + std::mem::size_of::<DrawUniform>()]
                .copy_from_slice(bytemuck::bytes_of(u));
        }
        self.queue
            .write_buffer(&self.uniforms, 0, &self.uniform_bytes);
    }

    fn clear_color(&self) -> wgpu::Color {
        let bg = self.config.background;
        wgpu::Color {
            r: bg[0] as f64,
            g: bg[1] as f64,
            b: bg[2] as f64,
            a: bg[3] as f64,
        }
    }

    /// The camera view of the target alone, without depth: the whole image (cleared), or
    /// inside each of `regions` the background and the target (the rest kept).
    fn encode_flat(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        regions: Option<&[PixelRect]>,
    ) -> Result<(), RenderError> {
        let target = self.target.as_ref().ok_or(RenderError::NoTarget)?;
        let load = match regions {
            Some(_) => wgpu::LoadOp::Load,
            None => wgpu::LoadOp::Clear(self.clear_color()),
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("camera view"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &self.targets.resolve_view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load,
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        let p = &self.pipelines;
        let lens = self.lens_drawn;
        let target_pipeline = p.get(
            match (target.analytic, target.picture) {
                (true, _) => Kind::FlatPlane,
                (false, true) => Kind::FlatPicture,
                (false, false) => Kind::FlatTexture,
            }
            .through_lens(lens),
        );
        let stride = DRAW_STRIDE as u32;
        pass.set_bind_group(1, &target.bind_group, &[]);
        let full = [PixelRect::from_corners(
            0,
            0,
            self.targets.width - 1,
            self.targets.height - 1,
        )];
        for r in regions.unwrap_or(&full) {
            if regions.is_some() {
                pass.set_scissor_rect(r.x, r.y, r.width, r.height);
                pass.set_pipeline(p.get(Kind::FlatFill));
                pass.set_bind_group(0, &self.draw_bind_group, &[SLOT_FILL * stride]);
                pass.draw(0..3, 0..1);
            }
            pass.set_pipeline(target_pipeline);
            pass.set_bind_group(0, &self.draw_bind_group, &[SLOT_TARGET * stride]);
            pass.set_vertex_buffer(0, target.quad.slice(..));
            pass.draw(0..6, 0..1);
            if let Some((buf, n)) = &target.dot_quads {
                pass.set_pipeline(p.get(Kind::FlatDots.through_lens(lens)));
                pass.set_vertex_buffer(0, buf.slice(..));
                pass.draw(0..*n, 0..1);
            }
        }
        Ok(())
    }

    /// The depth-tested scene: target, optional ground, meshes.
    fn encode_scene(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        meshes: &[MeshDraw<'_>],
        with_ground: bool,
    ) -> Result<(), RenderError> {
        let target = self.target.as_ref().ok_or(RenderError::NoTarget)?;
        let mut pass = self.begin_scene_pass(encoder);
        self.draw_target(&mut pass, target);
        let mut slot = SLOT_SCENE;
        if let (Some(g), true) = (&self.ground, with_ground && self.config.ground.is_some()) {
            pass.set_pipeline(self.pipelines.get(Kind::Ground));
            Self::draw_indexed(&mut pass, &self.draw_bind_group, slot, g);
            slot += 1;
        }
        if !meshes.is_empty() {
            pass.set_pipeline(self.pipelines.get(Kind::Mesh));
        }
        for m in meshes {
            let key = Arc::as_ptr(m.mesh) as usize;
            if let Some((_, g)) = self.meshes.get(&key) {
                if g.index_count > 0 {
                    Self::draw_indexed(&mut pass, &self.draw_bind_group, slot, g);
                }
            }
            slot += 1;
        }
        Ok(())
    }

    /// The scene's render pass: colour cleared to the background (through MSAA when on),
    /// depth cleared to the far plane.
    fn begin_scene_pass<'e>(&self, encoder: &'e mut wgpu::CommandEncoder) -> wgpu::RenderPass<'e> {
        let t = &self.targets;
        let (view, resolve) = match &t.msaa {
            Some(m) => (m, Some(&t.resolve_view)),
            None => (&t.resolve_view, None),
        };
        encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("scene"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: resolve,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(self.clear_color()),
                    store: if resolve.is_some() {
                        wgpu::StoreOp::Discard
                    } else {
                        wgpu::StoreOp::Store
                    },
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &t.depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        })
    }

    /// The target plane (bare, textured or a picture) and its analytic dots, depth-tested.
    fn draw_target(&self, pass: &mut wgpu::RenderPass<'_>, target: &TargetGpu) {
        let p = &self.pipelines;
        let lens = self.lens_drawn;
        let plane = match (target.analytic, target.picture) {
            (true, _) => Kind::TargetPlane,
            (false, true) => Kind::TargetPicture,
            (false, false) => Kind::TargetTexture,
        };
        pass.set_pipeline(p.get(plane.through_lens(lens)));
        pass.set_bind_group(
            0,
            &self.draw_bind_group,
            &[SLOT_TARGET * DRAW_STRIDE as u32],
        );
        pass.set_bind_group(1, &target.bind_group, &[]);
        pass.set_vertex_buffer(0, target.quad.slice(..));
        pass.draw(0..6, 0..1);
        if let Some((buf, n)) = &target.dot_quads {
            pass.set_pipeline(p.get(Kind::TargetDots.through_lens(lens)));
            pass.set_vertex_buffer(0, buf.slice(..));
            pass.draw(0..*n, 0..1);
        }
    }

    /// One indexed mesh with the uniforms of draw slot `slot`.
    fn draw_indexed(
        pass: &mut wgpu::RenderPass<'_>,
        bind_group: &wgpu::BindGroup,
        slot: u32,
        g: &GpuMesh,
    ) {
        pass.set_bind_group(0, bind_group, &[slot * DRAW_STRIDE as u32]);
        pass.set_vertex_buffer(0, g.vertices.slice(..));
        pass.set_index_buffer(g.indices.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..g.index_count, 0, 0..1);
    }

    /// Copy `copies` of the colour target into the read-back buffer, submit, wait, and write
    /// the rows into `image` (which has the targets' size).
    fn copy_and_read(
        &self,
        mut encoder: wgpu::CommandEncoder,
        copies: &[Copy],
        bytes: u64,
        image: &mut RgbaImage,
    ) -> Result<(), RenderError> {
        let t = &self.targets;
        for c in copies {
            encoder.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture: &t.resolve,
                    mip_level: 0,
                    origin: wgpu::Origin3d {
                        x: c.rect.x,
                        y: c.rect.y,
                        z: 0,
                    },
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer: &t.readback,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: c.offset,
                        bytes_per_row: Some(c.bytes_per_row),
                        rows_per_image: Some(c.rect.height),
                    },
                },
                wgpu::Extent3d {
                    width: c.rect.width,
                    height: c.rect.height,
                    depth_or_array_layers: 1,
                },
            );
        }
        self.queue.submit(Some(encoder.finish()));
        let slice = t.readback.slice(..bytes);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        match rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(RenderError::Readback(e.to_string())),
            Err(e) => return Err(RenderError::Readback(e.to_string())),
        }
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| RenderError::Readback(e.to_string()))?;
            let stride = 4 * image.width() as usize;
            let out: &mut [u8] = image;
            for c in copies {
                let row = 4 * c.rect.width as usize;
                for r in 0..c.rect.height as usize {
                    let src = c.offset as usize + r * c.bytes_per_row as usize;
                    let dst = (c.rect.y as usize + r) * stride + 4 * c.rect.x as usize;
                    out[dst..dst + row].copy_from_slice(&data[src..src + row]);
                }
            }
        }
        t.readback.unmap();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rects_clip_and_pack() {
        let r = PixelRect::from_corners(10, 20, 19, 24);
        assert_eq!((r.width, r.height), (10, 5));
        assert_eq!(PixelRect::from_corners(5, 5, 4, 9).area(), 0);
        let c = PixelRect::from_corners(630, 470, 700, 500)
            .clip(640, 480)
            .unwrap();
        assert_eq!((c.x, c.y, c.width, c.height), (630, 470, 10, 10));
        assert!(PixelRect::from_corners(640, 0, 650, 5)
            .clip(640, 480)
            .is_none());
        let (copies, bytes) = plan_copies(&[r, c], 1 << 20).unwrap();
        assert_eq!(copies[0].bytes_per_row, 256);
        assert_eq!(copies[1].offset, 256 * 5);
        assert_eq!(bytes, 256 * 5 + 256 * 10);
        assert!(plan_copies(&[r, c], 1000).is_none());
    }
}
