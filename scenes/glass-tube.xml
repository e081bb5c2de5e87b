<!-- An open glass tube (Mitsuba's cylinder given by p0, p1, radius) standing on a checkered disk: seen from outside, and through its open top from inside; refracted and internally reflected paths cross the tube wall from both sides. Modelled at unit scale and placed at 1/20 of it (the trailing scales): Mitsuba's JIT variants intersect cylinders in f32 with hit points about eps*|o/r|^2*r off the surface, which at unit scale exceeds their own ray offsets when the validation shrinks them to probe ill-conditioned samples (8 % of the pixels then lose light to self-hits); at 1/20 scale its offset floor (1 + |p|)*RayEpsilon keeps clear of that. -->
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
            <lookat origin="0.015, 0.12, 0.25" target="0, 0.0225, 0" up="0, 1, 0"/>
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
            <lookat origin="0.03, 0.175, 0.06" target="0.03, 0, 0.05" up="0, 0, -1"/>
        </transform>
        <float name="cutoff_angle" value="28"/>
        <float name="beam_width" value="18"/>
        <rgb name="intensity" value="0.075, 0.065, 0.05"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="-0.11" y="0.15" z="0.125"/>
        <rgb name="intensity" value="0.0225, 0.025, 0.03"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="0.01" y="0.13" z="-0.02"/>
        <rgb name="intensity" value="0.0075, 0.0075, 0.0075"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.12, 0.14, 0.18"/>
    </emitter>

    <!-- The floor: a disk of radius 3.2, checkered in its (r, phi) uv: rings and sectors. -->
    <shape type="disk" id="floor">
        <transform name="to_world"><scale value="3.2"/><rotate x="1" angle="-90"/><scale value="0.05"/></transform>
        <bsdf type="diffuse">
            <texture type="checkerboard" name="reflectance">
                <rgb name="color0" value="0.75, 0.72, 0.65"/>
                <rgb name="color1" value="0.25, 0.3, 0.35"/>
                <transform name="to_uv"><scale x="6" y="12"/></transform>
            </texture>
        </bsdf>
    </shape>
    <!-- An open glass tube given by p0, p1 and radius: seen from outside and, through its top,
         from inside. -->
    <shape type="cylinder" id="glass-tube">
        <transform name="to_world"><scale value="0.05"/></transform>
        <point name="p0" x="-1.05" y="0" z="0.1"/>
        <point name="p1" x="-1.05" y="1.1" z="0.1"/>
        <float name="radius" value="0.42"/>
        <bsdf type="dielectric">
            <float name="int_ior" value="1.5"/>
            <float name="ext_ior" value="1.0"/>
        </bsdf>
    </shape>
</scene>
