<!-- Textured diffuse surfaces: an 8-bit sRGB PNG floor (bilinear, repeat, to_uv), a float EXR wall (nearest, mirror), a 16-bit grey PNG (clamp), checkerboard spheres (sphere uv, rotated). -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="5"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 1.6, 4.5" target="0, 0.6, 0" up="0, 1, 0"/>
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
    <emitter type="point">
        <point name="position" x="1.5" y="3" z="2"/>
        <rgb name="intensity" value="14, 13, 12"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="-2" y="2.5" z="0.5"/>
        <rgb name="intensity" value="5, 6, 8"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.15, 0.18, 0.22"/>
    </emitter>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="textures/tiles.png"/>
                <transform name="to_uv"><scale x="2" y="1.5"/><translate x="0.1"/></transform>
            </texture>
        </bsdf>
    </shape>
    <texture type="bitmap" id="ramp">
        <string name="filename" value="textures/ramp.exr"/>
        <string name="filter_type" value="nearest"/>
        <string name="wrap_mode" value="mirror"/>
        <transform name="to_uv"><scale value="1.7"/><translate x="-0.3" y="-0.2"/></transform>
    </texture>
    <shape type="rectangle" id="wall">
        <transform name="to_world"><scale x="3" y="2"/><translate y="1.2" z="-1.5"/></transform>
        <bsdf type="diffuse"><ref name="reflectance" id="ramp"/></bsdf>
    </shape>
    <shape type="sphere" id="checker-sphere">
        <point name="center" x="-0.7" y="0.5" z="0"/>
        <float name="radius" value="0.5"/>
        <bsdf type="diffuse">
            <texture type="checkerboard" name="reflectance">
                <rgb name="color0" value="0.9, 0.8, 0.2"/>
                <rgb name="color1" value="0.1, 0.2, 0.6"/>
                <transform name="to_uv"><scale x="8" y="4"/></transform>
            </texture>
        </bsdf>
    </shape>
    <shape type="sphere" id="rotated-sphere">
        <transform name="to_world">
            <scale value="0.45"/><rotate x="0.6" y="0.8" angle="70"/><translate x="0.8" y="0.45" z="0.3"/>
        </transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="textures/grey16.png"/>
                <string name="wrap_mode" value="clamp"/>
            </texture>
        </bsdf>
    </shape>
</scene>
