<!-- A bitmap's format, Mitsuba's storage precision of its texels: five panels, each of one image stored one way. Top: the 16-bit grey PNG as auto (half precision) and as variant (f32, not rounded); the 8-bit PNG as fp16 (decoded from sRGB, then rounded to half). Bottom: the float EXR as float16 and the 8-bit PNG as uint8 (the same as auto). Half rounding changes a value by up to 2^-11 of itself, five times the exact check's tolerance, so a format read wrongly shows. -->
<scene version="3.0.0">
    <default name="spp" value="4"/>
    <default name="width" value="240"/>
    <default name="height" value="160"/>
    <default name="max_depth" value="2"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/>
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
        <point name="position" x="0.3" y="0.6" z="3.5"/>
        <rgb name="intensity" value="12, 12, 12"/>
    </emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.75" y="0.75"/><translate x="-1.7" y="0.8"/></transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="textures/grey16.png"/>
                <string name="format" value="auto"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.75" y="0.75"/><translate y="0.8"/></transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="textures/grey16.png"/>
                <string name="format" value="variant"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.75" y="0.75"/><translate x="1.7" y="0.8"/></transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="textures/tiles.png"/>
                <string name="format" value="fp16"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.75" y="0.75"/><translate x="-0.85" y="-0.8"/></transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="textures/ramp.exr"/>
                <string name="filter_type" value="nearest"/>
                <string name="format" value="float16"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.75" y="0.75"/><translate x="0.85" y="-0.8"/></transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="textures/tiles.png"/>
                <string name="format" value="uint8"/>
            </texture>
        </bsdf>
    </shape>
</scene>
