<!-- Analytic disks and cylinders: a checkered disk floor (uv r, phi) under a spot and a point light, a two-sided mirror tube seen from outside and into its open end, a two-sided checkered tube (uv phi, z), a flipped elliptic tube lit only inside, a flipped disk, a sheared elliptic plastic disk. Modelled at unit scale and placed at 1/5 of it (the trailing scales): Mitsuba's JIT variants intersect cylinders in f32 with hit points about eps*|o/r|^2*r off the surface, which at unit scale exceeds their own ray offsets when the validation shrinks them to probe ill-conditioned samples (its mirror-tube reflections then re-hit the tube); at 1/5 scale its offset floor (1 + |p|)*RayEpsilon keeps clear of that. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="5"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="48"/>
        <transform name="to_world">
            <lookat origin="0.06, 0.48, 1" target="0, 0.09, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <!-- A spot straight down whose cutoff and beam edges fall on the disk floor. -->
    <emitter type="spot">
        <transform name="to_world">
            <lookat origin="0.12, 0.7, 0.24" target="0.12, 0, 0.2" up="0, 0, -1"/>
        </transform>
        <float name="cutoff_angle" value="28"/>
        <float name="beam_width" value="18"/>
        <rgb name="intensity" value="1.2, 1.04, 0.8"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="-0.44" y="0.6" z="0.5"/>
        <rgb name="intensity" value="0.36, 0.4, 0.48"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.12, 0.14, 0.18"/>
    </emitter>

    <!-- The floor: a disk of radius 3.2, checkered in its (r, phi) uv: rings and sectors. -->
    <shape type="disk" id="floor">
        <transform name="to_world"><scale value="3.2"/><rotate x="1" angle="-90"/><scale value="0.2"/></transform>
        <bsdf type="diffuse">
            <texture type="checkerboard" name="reflectance">
                <rgb name="color0" value="0.75, 0.72, 0.65"/>
                <rgb name="color1" value="0.25, 0.3, 0.35"/>
                <transform name="to_uv"><scale x="2" y="8"/></transform>
            </texture>
        </bsdf>
    </shape>

    <!-- A two-sided mirror tube lying along z, its near end open towards the camera. -->
    <shape type="cylinder" id="mirror-tube">
        <transform name="to_world">
            <scale x="0.3" y="0.3" z="1.2"/><rotate z="1" angle="30"/><translate x="0.75" y="0.31" z="0.5"/><scale value="0.2"/>
        </transform>
        <bsdf type="twosided">
            <bsdf type="conductor">
                <string name="material" value="none"/>
            </bsdf>
        </bsdf>
    </shape>

    <!-- A two-sided checkered tube in its (phi, z) uv, standing, default p0, p1, radius. -->
    <shape type="cylinder" id="checker-tube">
        <transform name="to_world">
            <scale x="0.38" y="0.38" z="0.95"/><rotate x="1" angle="-90"/><translate x="1.35" y="0" z="-0.9"/><scale value="0.2"/>
        </transform>
        <bsdf type="twosided">
            <bsdf type="diffuse">
                <texture type="checkerboard" name="reflectance">
                    <rgb name="color0" value="0.85, 0.25, 0.2"/>
                    <rgb name="color1" value="0.95, 0.9, 0.8"/>
                    <transform name="to_uv"><scale x="6" y="2"/></transform>
                </texture>
            </bsdf>
        </bsdf>
    </shape>

    <!-- A flipped elliptic tube (non-uniform scale, normals inward): one-sided diffuse, so its
         outside is black and its inside, seen through the top, lit. -->
    <shape type="cylinder" id="flipped-elliptic-tube">
        <boolean name="flip_normals" value="true"/>
        <transform name="to_world">
            <scale x="0.45" y="0.22" z="0.7"/><rotate x="1" angle="-90"/><rotate y="1" angle="25"/><translate x="-0.15" y="0" z="-1.2"/><scale value="0.2"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.3, 0.75, 0.4"/>
        </bsdf>
    </shape>

    <!-- A disk whose to_world normal faces away from the camera, flipped back towards it. -->
    <shape type="disk" id="flipped-disk">
        <boolean name="flip_normals" value="true"/>
        <transform name="to_world">
            <scale value="0.35"/><rotate y="1" angle="180"/><rotate x="1" angle="-15"/><translate x="-1.9" y="0.9" z="-1.4"/><scale value="0.2"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8, 0.6, 0.2"/>
        </bsdf>
    </shape>

    <!-- A sheared, non-uniformly scaled disk (an ellipse), plastic, standing behind the tubes. -->
    <shape type="disk" id="elliptic-disk">
        <transform name="to_world">
            <matrix value="0.9 0.25 0 0.1   0 0.45 0.3 1.15   0.1 0 1 -2.2   0 0 0 1"/><scale value="0.2"/>
        </transform>
        <bsdf type="plastic">
            <rgb name="diffuse_reflectance" value="0.2, 0.3, 0.7"/>
            <float name="int_ior" value="1.5"/>
        </bsdf>
    </shape>
</scene>
