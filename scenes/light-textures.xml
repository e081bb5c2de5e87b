<!-- Textured delta lights: a spot projecting an 8-bit sRGB bitmap obliquely onto the floor, a spot with a checkerboard and an intensity read from a .spd file, a projector throwing a 5x4 float EXR (nearest) onto the floor and one throwing the 8x6 PNG onto the wall with its fov measured along y; the ball's reflectance is a .spd file too. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="5"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="55"/>
        <transform name="to_world">
            <lookat origin="0, 3.5, 6" target="0, 0.6, -0.5" up="0, 1, 0"/>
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

    <!-- The floor, y = 0, normal +y, and the back wall, z = -2, normal +z. -->
    <shape type="rectangle" id="floor">
        <transform name="to_world"><matrix value="5 0 0 0   0 0 1 0   0 -5 0 0   0 0 0 1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.7, 0.7"/></bsdf>
    </shape>
    <shape type="rectangle" id="wall">
        <transform name="to_world"><scale x="5" y="3"/><translate y="2" z="-2"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.6"/></bsdf>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="0.3" y="0.5" z="0.6"/>
        <float name="radius" value="0.5"/>
        <bsdf type="diffuse"><spectrum name="reflectance" filename="spectra/ball.spd"/></bsdf>
    </shape>

    <!-- A slanted spot from the left with the tiles image: its rows and columns both show. -->
    <emitter type="spot">
        <transform name="to_world">
            <lookat origin="-3, 3.5, 1.5" target="-1.4, 0, 0.3" up="0, 1, 0"/>
        </transform>
        <float name="cutoff_angle" value="28"/>
        <float name="beam_width" value="22"/>
        <rgb name="intensity" value="30, 30, 30"/>
        <texture type="bitmap" name="texture">
            <string name="filename" value="textures/tiles.png"/>
        </texture>
    </emitter>
    <!-- A spot straight down on the ball's right with a checkerboard (4 x 3 cells). -->
    <emitter type="spot">
        <transform name="to_world">
            <lookat origin="1.8, 4, 1.0" target="1.8, 0, 1.0" up="0, 0, -1"/>
        </transform>
        <float name="cutoff_angle" value="20"/>
        <spectrum name="intensity" filename="spectra/lamp.spd"/>
        <texture type="checkerboard" name="texture">
            <rgb name="color0" value="1, 0.9, 0.5"/>
            <rgb name="color1" value="0.2, 0.3, 0.9"/>
            <transform name="to_uv"><scale x="2" y="1.5"/></transform>
        </texture>
    </emitter>
    <!-- A projector facing down throwing the 5x4 EXR (aspect 1.25) onto the floor. -->
    <emitter type="projector">
        <transform name="to_world">
            <lookat origin="-0.6, 4, -0.9" target="-0.6, 0, -0.9" up="0, 0, -1"/>
        </transform>
        <float name="fov" value="24"/>
        <float name="scale" value="1.5"/>
        <texture type="bitmap" name="irradiance">
            <string name="filename" value="textures/ramp.exr"/>
            <string name="filter_type" value="nearest"/>
        </texture>
    </emitter>
    <!-- A projector from the right throwing the 8x6 PNG (aspect 4/3) onto the wall, fov along y. -->
    <emitter type="projector">
        <transform name="to_world">
            <lookat origin="3.5, 1.5, 2.5" target="1.8, 1.4, -2" up="0, 1, 0"/>
        </transform>
        <float name="fov" value="18"/>
        <string name="fov_axis" value="y"/>
        <float name="scale" value="3"/>
        <texture type="bitmap" name="irradiance">
            <string name="filename" value="textures/tiles.png"/>
        </texture>
    </emitter>
</scene>
