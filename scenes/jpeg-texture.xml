<!-- A JPEG bitmap (4:2:0 chroma subsampling, a photograph under a fine colour checker) on a diffuse square that fills the view, read nearest-texel: each texel is a block of pixels, so a decoder that rounds one byte differently from Mitsuba's libjpeg-turbo shows. -->
<scene version="3.0.0">
    <default name="spp" value="4"/>
    <default name="width" value="192"/>
    <default name="height" value="160"/>
    <default name="max_depth" value="2"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 0, 2.9" target="0, 0, 0" up="0, 1, 0"/>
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
        <point name="position" x="0.5" y="0.7" z="3"/>
        <rgb name="intensity" value="10, 10, 10"/>
    </emitter>
    <shape type="rectangle" id="photo">
        <transform name="to_world"><scale x="1.2" y="1"/></transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="textures/portrait-checker-420.jpg"/>
                <string name="filter_type" value="nearest"/>
            </texture>
        </bsdf>
    </shape>
</scene>
