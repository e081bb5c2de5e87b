<!-- An orthographic camera (Mitsuba's `orthographic`, to_world scaled to a 3 x 2 view,
     tilted): parallel rays onto a glass sphere, a mirror sphere and a checkered floor lit by
     two point lights, with a constant background seen past the floor's edge. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="5"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="orthographic">
        <float name="near_clip" value="0.5"/>
        <float name="far_clip" value="40"/>
        <transform name="to_world">
            <scale x="3" y="3" z="1"/>
            <lookat origin="4, 5, 8" target="0, 0.2, 0" up="0, 1, 0"/>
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

    <emitter type="constant">
        <rgb name="radiance" value="0.2, 0.25, 0.35"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="-3" y="6" z="4"/>
        <rgb name="intensity" value="40, 40, 40"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="3" y="2" z="-2"/>
        <rgb name="intensity" value="6, 5, 4"/>
    </emitter>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="3"/>
        </transform>
        <bsdf type="diffuse">
            <texture type="checkerboard" name="reflectance">
                <rgb name="color0" value="0.8, 0.8, 0.75"/>
                <rgb name="color1" value="0.15, 0.2, 0.3"/>
                <transform name="to_uv"><scale value="6"/></transform>
            </texture>
        </bsdf>
    </shape>
    <shape type="sphere" id="glass">
        <point name="center" x="-0.9" y="0.8" z="0.3"/>
        <float name="radius" value="0.8"/>
        <bsdf type="dielectric"><float name="int_ior" value="1.5"/><float name="ext_ior" value="1.0"/></bsdf>
    </shape>
    <shape type="sphere" id="mirror">
        <point name="center" x="1.0" y="0.6" z="-0.6"/>
        <float name="radius" value="0.6"/>
        <bsdf type="conductor"/>
    </shape>
</scene>
